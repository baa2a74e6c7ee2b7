//! CPU-only: every WGSL kernel parses and validates with naga, and its entry point, workgroup
//! size, bindings and params struct layout match the Rust side's `KernelDesc`.

use autorig::gpu::BindingKind;
use autorig::kernels::KERNELS;
use naga::{AddressSpace, StorageAccess, TypeInner};

#[test]
fn every_kernel_matches_its_rust_description() {
    for desc in KERNELS {
        let module = naga::front::wgsl::parse_str(desc.source)
            .unwrap_or_else(|e| panic!("{}: {}", desc.path, e.emit_to_string(desc.source)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            // Only the kernels that declare f64 may use it: the rest must build on every adapter.
            if desc.needs_f64() {
                naga::valid::Capabilities::FLOAT64
            } else {
                naga::valid::Capabilities::empty()
            },
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{}: validation: {e:?}", desc.path));

        // File stem = kernel name = entry point.
        let stem = std::path::Path::new(desc.path).file_stem().unwrap();
        assert_eq!(
            stem, desc.name,
            "{}: file stem is the kernel name",
            desc.path
        );
        assert_eq!(
            module.entry_points.len(),
            1,
            "{}: one entry point",
            desc.path
        );
        let ep = &module.entry_points[0];
        assert_eq!(
            ep.name, desc.name,
            "{}: entry point is named after the kernel",
            desc.path
        );
        assert_eq!(
            ep.stage,
            naga::ShaderStage::Compute,
            "{}: compute stage",
            desc.path
        );
        assert_eq!(
            ep.workgroup_size,
            [desc.workgroup_size, 1, 1],
            "{}: workgroup size",
            desc.path
        );

        // Bindings: same names, same order, same address spaces.
        let mut bound: Vec<(u32, String, AddressSpace, naga::Handle<naga::Type>)> = module
            .global_variables
            .iter()
            .filter_map(|(_, v)| {
                let b = v.binding.as_ref()?;
                assert_eq!(b.group, 0, "{}: everything in group 0", desc.path);
                Some((b.binding, v.name.clone().unwrap_or_default(), v.space, v.ty))
            })
            .collect();
        bound.sort_by_key(|b| b.0);
        assert_eq!(
            bound.len(),
            desc.bindings.len(),
            "{}: binding count",
            desc.path
        );
        for (i, ((index, name, space, _), rust)) in bound.iter().zip(desc.bindings).enumerate() {
            assert_eq!(
                *index as usize, i,
                "{}: bindings are dense from 0",
                desc.path
            );
            assert_eq!(name, rust.name, "{}: binding {i} name", desc.path);
            let expected = match rust.kind {
                BindingKind::Uniform => AddressSpace::Uniform,
                BindingKind::StorageRead => AddressSpace::Storage {
                    access: StorageAccess::LOAD,
                },
                BindingKind::StorageReadWrite => AddressSpace::Storage {
                    access: StorageAccess::LOAD | StorageAccess::STORE,
                },
            };
            assert_eq!(
                *space, expected,
                "{}: binding {i} ({name}) address space",
                desc.path
            );
        }

        // Params struct (binding 0): name, member names, offsets, size.
        let (_, _, space, ty) = &bound[0];
        assert_eq!(
            *space,
            AddressSpace::Uniform,
            "{}: binding 0 is the params",
            desc.path
        );
        let t = &module.types[*ty];
        assert_eq!(
            t.name.as_deref(),
            Some(desc.params.name),
            "{}: params struct name",
            desc.path
        );
        let TypeInner::Struct { members, span } = &t.inner else {
            panic!("{}: params is a struct", desc.path)
        };
        assert_eq!(
            *span as usize, desc.params.size,
            "{}: params size",
            desc.path
        );
        assert_eq!(
            members.len(),
            desc.params.fields.len(),
            "{}: params fields",
            desc.path
        );
        for (m, (name, offset)) in members.iter().zip(desc.params.fields) {
            assert_eq!(
                m.name.as_deref(),
                Some(*name),
                "{}: params field order",
                desc.path
            );
            assert_eq!(
                m.offset as usize, *offset,
                "{}: offset of {name}",
                desc.path
            );
        }

        // Header: says where the twin is.
        let header: String = desc
            .source
            .lines()
            .take_while(|l| l.starts_with("//"))
            .collect::<Vec<_>>()
            .join("\n");
        assert!(
            header.contains("CPU twin:")
                && header.contains("Bindings")
                && header.contains("Dispatch"),
            "{}: header documents dispatch, bindings and CPU twin",
            desc.path
        );
    }
}

#[test]
fn every_shader_file_is_a_listed_kernel() {
    fn walk(dir: &std::path::Path, out: &mut Vec<String>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "wgsl") {
                out.push(p.to_string_lossy().replace('\\', "/"));
            }
        }
    }
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    walk(&root.join("shaders"), &mut files);
    let render = autorig::preview::gpu::RENDER_SHADERS;
    for f in &files {
        let rel = f.strip_prefix(&format!("{}/", root.display())).unwrap();
        assert!(
            KERNELS.iter().any(|k| k.path == rel) || render.iter().any(|r| r.0 == rel),
            "{rel} is not listed in kernels::KERNELS or preview::gpu::RENDER_SHADERS"
        );
    }
    assert_eq!(files.len(), KERNELS.len() + render.len());
    // The render shaders parse, validate and have their entry points.
    for (path, source, entries) in render {
        let module = naga::front::wgsl::parse_str(source)
            .unwrap_or_else(|e| panic!("{path}: {}", e.emit_to_string(source)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{path}: {e:?}"));
        for e in *entries {
            assert!(
                module.entry_points.iter().any(|p| p.name == *e),
                "{path}: no entry point {e}"
            );
        }
    }
}
