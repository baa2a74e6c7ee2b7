//! Fuzzes the glTF loader, validation and cleaning (`autorig::testing::exercise_loader`): input
//! that starts with the GLB magic goes to the binary container's path, anything else to the
//! JSON one, so one target and one corpus cover both.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let format = if data.starts_with(b"glTF") {
        autorig::mesh::Format::Glb
    } else {
        autorig::mesh::Format::Gltf
    };
    let _ = autorig::testing::exercise_loader(data, format);
});
