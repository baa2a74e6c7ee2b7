//! Fuzzes the FBX loader (ufbx), validation and cleaning (`autorig::testing::exercise_loader`).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = autorig::testing::exercise_loader(data, autorig::mesh::Format::Fbx);
});
