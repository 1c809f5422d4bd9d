//! Scene loading (the reference Cornell box, numerically), bad-file errors, and the ray caster's
//! geometry core (BVH against brute force, camera rays, closed rooms, watertight box edges).
//!
//! Randomised tests print their seed; set `PM_SEED=<u64>` to rerun one.

use std::ops::Range;
use std::path::{Path, PathBuf};

use glam::{DVec3, Vec3};
use pm_model::ray_caster::bvh::Bvh;
use pm_model::ray_caster::geometry::{brute_force, Ray, Shape, EDGE_EPSILON};
use pm_model::scene::{self, MaterialKind, ObjectShape, Scene, SceneErrorKind};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

fn scenes_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes")
}

fn load(name: &str) -> Scene {
    let path = scenes_dir().join(name);
    scene::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn rng(test: &str) -> Pcg64 {
    Pcg64::seed_from_u64(pm_model::sampling::seed_from_env(test, 1))
}

fn v(x: f64, y: f64, z: f64) -> DVec3 {
    DVec3::new(x, y, z)
}

fn rand_in(r: &mut Pcg64, lo: f32, hi: f32) -> Vec3 {
    Vec3::new(
        r.random_range(lo..hi),
        r.random_range(lo..hi),
        r.random_range(lo..hi),
    )
}

fn rand_dir(r: &mut Pcg64) -> Vec3 {
    loop {
        let d = rand_in(r, -1.0, 1.0);
        let l = d.length_squared();
        if l > 1e-4 && l <= 1.0 {
            return d / l.sqrt();
        }
    }
}

fn object<'a>(s: &'a Scene, name: &str) -> &'a scene::Object {
    s.objects()
        .iter()
        .find(|o| o.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("no object {name}"))
}

#[test]
fn cornell_box_matches_the_reference() {
    let s = load("cornell_box.toml");
    let cam = s.camera();
    assert_eq!(cam.position, v(0.0, 0.0, 3.9));
    assert_eq!(cam.look_at, DVec3::ZERO);
    assert_eq!(cam.up, DVec3::Y);
    assert_eq!(cam.fov_deg, 39.3077);
    assert_eq!((cam.width, cam.height), (256, 256));
    assert_eq!(s.run().filter, scene::PixelFilter::Box);

    let lambert = |name: &str| {
        let i = s.material_index(name).unwrap_or_else(|| panic!("{name}"));
        assert_eq!(s.materials()[i].name, name);
        match s.materials()[i].kind {
            MaterialKind::Lambertian { reflectance } => reflectance,
            k => panic!("{name}: {k:?}"),
        }
    };
    assert_eq!(lambert("white"), v(0.885809, 0.698859, 0.666422));
    assert_eq!(lambert("red"), v(0.570068, 0.0430135, 0.0443706));
    assert_eq!(lambert("green"), v(0.105421, 0.37798, 0.076425));
    assert_eq!(s.materials().len(), 3);

    type Row = (&'static str, [[f64; 3]; 4], [f64; 3], &'static str);
    let quads: [Row; 5] = [
        (
            "floor",
            [
                [-1., -1., 1.],
                [1., -1., 1.],
                [1., -1., -1.],
                [-1., -1., -1.],
            ],
            [0., 1., 0.],
            "white",
        ),
        (
            "ceiling",
            [[-1., 1., -1.], [1., 1., -1.], [1., 1., 1.], [-1., 1., 1.]],
            [0., -1., 0.],
            "white",
        ),
        (
            "back",
            [
                [-1., -1., -1.],
                [1., -1., -1.],
                [1., 1., -1.],
                [-1., 1., -1.],
            ],
            [0., 0., 1.],
            "white",
        ),
        (
            "green wall",
            [[1., -1., -1.], [1., -1., 1.], [1., 1., 1.], [1., 1., -1.]],
            [-1., 0., 0.],
            "green",
        ),
        (
            "red wall",
            [
                [-1., -1., 1.],
                [-1., -1., -1.],
                [-1., 1., -1.],
                [-1., 1., 1.],
            ],
            [1., 0., 0.],
            "red",
        ),
    ];
    for (name, corners, normal, material) in quads {
        let o = object(&s, name);
        let ObjectShape::Quad(q) = &o.shape else {
            panic!("{name} is not a quad")
        };
        assert_eq!(q.corners, corners.map(DVec3::from_array), "{name}");
        assert_eq!(q.normal, DVec3::from_array(normal), "{name}");
        // The convention: (c1 - c0) x (c2 - c1) points along the reference normal.
        let c = q.corners;
        assert_eq!(
            (c[1] - c[0]).cross(c[2] - c[1]).normalize(),
            q.normal,
            "{name}"
        );
        assert_eq!(q.area, 4.0, "{name}");
        assert_eq!(Some(o.material), s.material_index(material), "{name}");
        assert_eq!(o.prims.len(), 2);
        for p in &s.primitives()[o.prims.clone()] {
            let Shape::Triangle(t) = p.shape else {
                panic!("{name}")
            };
            assert_eq!(t.normal, q.normal.as_vec3(), "{name}");
            assert_eq!(p.material as usize, o.material);
            assert_eq!(p.light, None);
        }
    }

    let boxes = [
        (
            "large box",
            [
                [0.28491, 0.0, 0.093949, -0.33],
                [0.0, 0.61, 0.0, -0.40],
                [-0.093949, 0.0, 0.28491, -0.28],
            ],
        ),
        (
            "small box",
            [
                [0.286891, 0.0, -0.087712, 0.335],
                [0.0, 0.3, 0.0, -0.70],
                [0.087712, 0.0, 0.286891, 0.38],
            ],
        ),
    ];
    for (name, m) in boxes {
        let o = object(&s, name);
        assert_eq!(o.shape, ObjectShape::Box { transform: m }, "{name}");
        assert_eq!(Some(o.material), s.material_index("white"));
        assert_eq!(o.prims.len(), 12);
    }
    assert_eq!(s.objects().len(), 7);

    assert_eq!(s.lights().len(), 1);
    let l = &s.lights()[0];
    assert_eq!(
        l.quad.corners,
        [
            v(-0.23, 0.99, -0.18),
            v(0.23, 0.99, -0.18),
            v(0.23, 0.99, 0.2),
            v(-0.23, 0.99, 0.2)
        ]
    );
    assert_eq!(l.normal(), v(0.0, -1.0, 0.0));
    assert_eq!(l.radiance, v(18.387, 13.9873, 6.75357));
    assert!((l.area() - 0.46 * 0.38).abs() < 1e-15, "{}", l.area());
    assert_eq!(l.material, s.material_index("white"));
    assert_eq!(l.prims.len(), 2);
    for p in &s.primitives()[l.prims.clone()] {
        assert_eq!(p.light, Some(0));
        let Shape::Triangle(t) = p.shape else {
            panic!("light")
        };
        assert_eq!(t.normal, Vec3::NEG_Y);
    }
    assert_eq!(s.primitives().len(), 5 * 2 + 2 * 12 + 2);

    // The large box reaches 0.01 below the floor (y = -0.40 - 0.61), so the bounds do too.
    let (lo, hi) = s.bounds();
    assert_eq!(lo, v(-1.0, -0.40 - 0.61, -1.0));
    assert_eq!(hi, DVec3::ONE);
    let f = s.position_frame();
    assert_eq!(f.origin(), lo);
    assert_eq!(f.step(), (1.0 - lo.y) / 65535.0);
    assert!(s.warnings().is_empty(), "{:?}", s.warnings());
}

#[test]
fn caustics_and_tiny_scenes_load() {
    let s = load("cornell_caustics.toml");
    let spheres: Vec<_> = s
        .objects()
        .iter()
        .filter_map(|o| match o.shape {
            ObjectShape::Sphere { centre, radius } => Some((centre, radius, o.material)),
            _ => None,
        })
        .collect();
    assert_eq!(spheres.len(), 2);
    assert_eq!((spheres[0].0, spheres[0].1), (v(-0.45, -0.6, -0.3), 0.4));
    assert_eq!((spheres[1].0, spheres[1].1), (v(0.45, -0.6, 0.3), 0.4));
    assert!(matches!(
        s.materials()[spheres[0].2].kind,
        MaterialKind::Mirror { reflectance } if reflectance == DVec3::ONE
    ));
    assert_eq!(
        s.materials()[spheres[1].2].kind,
        MaterialKind::Dielectric { ior: 1.5 }
    );
    assert_eq!(s.lights()[0].radiance, v(18.387, 13.9873, 6.75357));
    assert_eq!(s.bounds(), (DVec3::splat(-1.0), DVec3::ONE));
    assert!(s.warnings().is_empty(), "{:?}", s.warnings());

    let t = load("tiny.toml");
    assert_eq!((t.camera().width, t.camera().height), (16, 16));
    assert_eq!(t.run().global_photons, 2000);
    let mesh = object(&t, "tetrahedron");
    assert!(matches!(mesh.shape, ObjectShape::Mesh { triangles: 4, .. }));
    // Mesh faces point outwards (counter-clockwise OBJ faces).
    let centre = Vec3::new(0.3, 0.3, -0.5);
    for p in &t.primitives()[mesh.prims.clone()] {
        let Shape::Triangle(tri) = p.shape else {
            panic!()
        };
        assert!(tri.normal.dot((tri.v0 + tri.v1 + tri.v2) / 3.0 - centre) > 0.0);
    }
    assert!(t.warnings().is_empty(), "{:?}", t.warnings());
}

/// 1-based line of the fixture's `# <- error` marker.
fn marker_line(text: &str) -> usize {
    text.lines()
        .position(|l| l.contains("# <- error"))
        .map(|i| i + 1)
        .unwrap_or(0)
}

#[test]
fn bad_files_name_file_key_and_line() {
    use SceneErrorKind::*;
    let cases: &[(&str, &str, SceneErrorKind)] = &[
        ("unknown_key", "camera.fovv", Schema),
        ("wrong_type", "geometry[1].radius", Schema),
        ("missing_field", "geometry[1].material", Schema),
        ("unknown_type", "geometry[1].type", Schema),
        ("key_of_other_type", "geometry[1].corners", Schema),
        ("negative_photons", "run.global_photons", Schema),
        ("syntax", "run.k", Syntax),
        ("zero_area_quad", "geometry[0].corners", Degenerate),
        ("non_planar_quad", "geometry[0].corners", Degenerate),
        ("zero_radius", "geometry[1].radius", Degenerate),
        ("negative_radius", "geometry[1].radius", Degenerate),
        ("singular_box", "geometry[2].transform", Degenerate),
        ("zero_area_light", "lights[0].corners", Degenerate),
        ("nan", "camera.look_at[1]", NonFinite),
        ("inf_radius", "geometry[1].radius", NonFinite),
        ("unknown_material", "geometry[1].material", UnknownMaterial),
        ("k_zero", "run.k", Value),
        ("width_zero", "camera.width", Value),
        ("missing_obj", "geometry[2].path", Mesh),
    ];
    let dir = scenes_dir().join("bad");
    let mut listed = 0;
    for entry in std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{e}")) {
        let name = entry.map(|e| e.file_name()).unwrap_or_default();
        listed += usize::from(name.to_string_lossy().ends_with(".toml"));
    }
    assert_eq!(
        listed,
        cases.len(),
        "every fixture in scenes/bad is checked"
    );
    for &(name, key, kind) in cases {
        let path = dir.join(format!("{name}.toml"));
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{e}"));
        let err = match scene::load(&path) {
            Ok(_) => panic!("{name}: loaded"),
            Err(e) => e,
        };
        let shown = err.to_string();
        println!("{shown}");
        assert_eq!((err.key.as_str(), err.kind), (key, kind), "{name}: {shown}");
        assert_eq!(err.line, Some(marker_line(&text)), "{name}: {shown}");
        assert!(
            shown.contains(&path.display().to_string()),
            "{name}: {shown}"
        );
        assert!(shown.contains(key), "{name}: {shown}");
        assert!(
            shown.contains(&format!(":{}:", marker_line(&text))),
            "{name}: {shown}"
        );
    }
    let missing = scenes_dir().join("bad/does_not_exist.toml");
    let err = scene::load(&missing).err().map(|e| (e.kind, e.to_string()));
    assert!(
        matches!(&err, Some((Io, m)) if m.contains("does_not_exist.toml")),
        "{err:?}"
    );
}

#[test]
fn inline_errors_and_meshes() {
    let base = std::fs::read_to_string(scenes_dir().join("tiny.toml")).unwrap_or_default();
    let origin = scenes_dir().join("inline.toml").display().to_string();
    let ok = scene::parse(&base, &origin).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(ok.objects().len(), 9);
    // A mirroring transform keeps the mesh's faces pointing outwards.
    let mirrored = base.replace("[0.15, 0.0, 0.0, 0.3]", "[-0.15, 0.0, 0.0, 0.3]");
    let m = scene::parse(&mirrored, &origin).unwrap_or_else(|e| panic!("{e}"));
    let mesh = object(&m, "tetrahedron");
    for p in &m.primitives()[mesh.prims.clone()] {
        let Shape::Triangle(t) = p.shape else {
            panic!()
        };
        let c = (t.v0 + t.v1 + t.v2) / 3.0 - Vec3::new(0.3, 0.3, -0.5);
        assert!(t.normal.dot(c) > 0.0);
    }
    let bad: &[(&str, &str, &str)] = &[
        ("fov = 90.0", "fov = 180.0", "camera.fov"),
        ("k = 10", "k = 10\ntile_size = [32, 16]", "run.tile_size"),
        ("k = 10", "k = 10\nmax_radius = -1.0", "run.max_radius"),
        (
            "k = 10",
            "k = 10\nfinal_gather_rays = 0",
            "run.final_gather_rays",
        ),
        (
            "radiance = [10.0, 10.0, 10.0]",
            "radiance = [0.0, 0.0, 0.0]",
            "lights[0].radiance",
        ),
        (
            "reflectance = [0.8, 0.1, 0.1]",
            "reflectance = [1.8, 0.1, 0.1]",
            "materials[1].reflectance",
        ),
        (
            "type = \"mirror\"",
            "type = \"mirror\"\nior = 1.2",
            "materials[2].ior",
        ),
        ("name = \"red\"", "name = \"white\"", "materials[1].name"),
    ];
    for &(from, to, key) in bad {
        assert!(base.contains(from), "{from}");
        let text = base.replacen(from, to, 1);
        match scene::parse(&text, &origin) {
            Ok(_) => panic!("{key}: accepted"),
            Err(e) => {
                assert_eq!(e.key, key, "{e}");
                assert!(e.line.is_some(), "{e}");
                assert!(e.to_string().contains("inline.toml"), "{e}");
            }
        }
    }
    // Without lights.
    let cut = base.find("[[lights]]").unwrap_or(base.len());
    let run = base.find("[run]").unwrap_or(base.len());
    let text = format!("{}{}", &base[..cut], &base[run..]);
    assert_eq!(
        scene::parse(&text, &origin).err().map(|e| e.key),
        Some("lights".into())
    );
}

/// Random rays: from anywhere around the scene, and the camera's primary rays.
fn check_bvh(s: &Scene, r: &mut Pcg64, n: usize) {
    let bvh = Bvh::build(s.primitives());
    let (lo, hi) = s.bounds();
    let (lo, hi) = (lo.as_vec3() - 0.5, hi.as_vec3() + 0.5);
    let mut hits = 0;
    for i in 0..n {
        let ray = if i % 4 == 0 {
            s.camera().ray(
                r.random_range(0.0..f64::from(s.camera().width)),
                r.random_range(0.0..f64::from(s.camera().height)),
            )
        } else {
            let o = Vec3::new(
                r.random_range(lo.x..hi.x),
                r.random_range(lo.y..hi.y),
                r.random_range(lo.z..hi.z),
            );
            Ray::new(o, rand_dir(r) * r.random_range(0.5f32..2.0))
        };
        let t_min = if i % 3 == 0 { 1e-4 } else { 0.0 };
        let a = bvh.intersect(&ray, t_min, f32::INFINITY);
        let b = brute_force(s.primitives(), &ray, t_min, f32::INFINITY);
        assert_eq!(a, b, "{ray:?}");
        hits += usize::from(a.is_some());
        let t_max = r.random_range(0.0f32..4.0);
        let near = bvh.intersect(&ray, t_min, t_max);
        assert_eq!(
            bvh.occluded_between(&ray, t_min, t_max),
            near.is_some(),
            "{ray:?}"
        );
        assert_eq!(
            bvh.occluded(&ray, t_max),
            bvh.intersect(&ray, 0.0, t_max).is_some()
        );
        if let Some(h) = near {
            assert!(h.t > t_min && h.t < t_max);
        }
    }
    assert!(hits > n / 4, "{hits} of {n}");
}

#[test]
fn bvh_equals_brute_force() {
    let mut r = rng("bvh_equals_brute_force");
    for name in ["cornell_box.toml", "cornell_caustics.toml", "tiny.toml"] {
        let s = load(name);
        check_bvh(&s, &mut r, 20_000);
        assert!(s.bvh().depth() <= 8, "{name}: depth {}", s.bvh().depth());
    }
}

/// Entry parameter of the ray into the box `M [-1, 1]^3` (f64 slab test in box coordinates).
fn box_entry(m: &[[f64; 4]; 3], o: DVec3, d: DVec3) -> Option<f64> {
    let lin = glam::DMat3::from_cols(
        v(m[0][0], m[1][0], m[2][0]),
        v(m[0][1], m[1][1], m[2][1]),
        v(m[0][2], m[1][2], m[2][2]),
    );
    let inv = lin.inverse();
    let lo = inv * (o - v(m[0][3], m[1][3], m[2][3]));
    let ld = inv * d;
    let (mut near, mut far) = (f64::NEG_INFINITY, f64::INFINITY);
    for a in 0..3 {
        let t0 = (-1.0 - lo[a]) / ld[a];
        let t1 = (1.0 - lo[a]) / ld[a];
        near = near.max(t0.min(t1));
        far = far.min(t0.max(t1));
    }
    (near <= far && near > 0.0).then_some(near)
}

#[test]
fn centre_ray_hits_the_large_box() {
    let s = load("cornell_box.toml");
    let cam = s.camera();
    let ray = cam.ray(f64::from(cam.width) / 2.0, f64::from(cam.height) / 2.0);
    assert_eq!(ray.origin, Vec3::new(0.0, 0.0, 3.9));
    assert_eq!(ray.dir, Vec3::NEG_Z);
    let hit = s
        .bvh()
        .intersect(&ray, 0.0, f32::INFINITY)
        .unwrap_or_else(|| panic!("no hit"));
    // The large box stands in front of the back wall at x = y = 0: its front face is hit
    // first, at z = -0.0729 (computed here by a slab test in the box's own coordinates).
    let large = object(&s, "large box");
    let ObjectShape::Box { transform } = large.shape else {
        panic!()
    };
    let t = box_entry(&transform, v(0.0, 0.0, 3.9), v(0.0, 0.0, -1.0)).unwrap_or(f64::NAN);
    let z = 3.9 - t;
    assert!((z - -0.072_87).abs() < 1e-4, "z = {z}");
    assert!(large.prims.contains(&(hit.prim as usize)), "{hit:?}");
    assert!((f64::from(hit.point.z) - z).abs() < 1e-5, "{hit:?} vs {z}");
    assert!((f64::from(hit.t) - t).abs() < 1e-5);
    assert!(hit.normal.dot(ray.dir) < 0.0, "faces the camera: {hit:?}");
    let back = object(&s, "back");
    // Beside the boxes (towards the top of the image) the centre column sees the back wall.
    let up = cam.ray(f64::from(cam.width) / 2.0, f64::from(cam.height) * 0.3);
    let h = s.bvh().intersect(&up, 0.0, f32::INFINITY);
    assert!(h.is_some_and(|h| back.prims.contains(&(h.prim as usize)) && h.point.z == -1.0));
}

#[test]
fn image_orientation() {
    let s = load("cornell_box.toml");
    let cam = s.camera();
    let (w, h) = (f64::from(cam.width), f64::from(cam.height));
    let bvh = s.bvh();
    let sees = |x: f64, y: f64| -> Range<usize> {
        let hit = bvh.intersect(&cam.ray(x, y), 0.0, f32::INFINITY);
        let p = hit.map_or(usize::MAX, |h| h.prim as usize);
        s.objects()
            .iter()
            .map(|o| o.prims.clone())
            .chain(s.lights().iter().map(|l| l.prims.clone()))
            .find(|r| r.contains(&p))
            .unwrap_or(0..0)
    };
    // The outermost pixels look just past the room's open front edge (the walls end at
    // z = 1, those rays reach x = +-1 at z = 1.1): that is the reference's framing.
    assert_eq!(sees(0.5, h / 2.0), 0..0);
    assert_eq!(sees(0.1 * w, h / 2.0), object(&s, "red wall").prims);
    assert_eq!(sees(0.9 * w, h / 2.0), object(&s, "green wall").prims);
    assert_eq!(sees(w / 4.0, 0.1 * h), object(&s, "ceiling").prims);
    assert_eq!(sees(w / 2.0, 0.14 * h), s.lights()[0].prims);
    assert_eq!(sees(w / 4.0, 0.9 * h), object(&s, "floor").prims);
}

/// Parameter at which a ray from inside `[-1, 1]^3` leaves it, and the axis/sign of that face.
fn cube_exit(o: Vec3, d: Vec3) -> (f32, usize, f32) {
    let mut best = (f32::INFINITY, 0, 0.0);
    for a in 0..3 {
        if d[a] != 0.0 {
            let s = d[a].signum();
            let t = (s - o[a]) / d[a];
            if t < best.0 {
                best = (t, a, s);
            }
        }
    }
    best
}

#[test]
fn rooms_do_not_leak() {
    let mut r = rng("rooms_do_not_leak");
    let cornell = load("cornell_box.toml");
    let tiny = load("tiny.toml");
    for (s, open_front) in [(&cornell, true), (&tiny, false)] {
        let bvh = s.bvh();
        let mut escaped = 0;
        let n = 100_000;
        for i in 0..n {
            let o = rand_in(&mut r, -0.999, 0.999);
            // Every fourth ray aims exactly at a point on an edge or corner of the room.
            let d = if i % 4 == 0 {
                let mut target = rand_in(&mut r, -1.0, 1.0);
                let a = r.random_range(0..3usize);
                let b = (a + r.random_range(1..3usize)) % 3;
                target[a] = if r.random::<bool>() { 1.0 } else { -1.0 };
                target[b] = if r.random::<bool>() { 1.0 } else { -1.0 };
                if i % 8 == 0 {
                    target = Vec3::new(1.0, 1.0, 1.0).copysign(rand_in(&mut r, -1.0, 1.0));
                }
                target - o
            } else {
                rand_dir(&mut r)
            };
            let ray = Ray::new(o, d);
            let (t_exit, axis, sign) = cube_exit(o, d);
            match bvh.intersect(&ray, 0.0, f32::INFINITY) {
                // Triangles reach EDGE_EPSILON (barycentric) past their edges, so a wall may be
                // hit up to 2 * 2^-17 of its size beyond the room's open front edge.
                Some(h) => assert!(
                    h.point.abs().max_element() <= 1.0 + 4.0 * EDGE_EPSILON,
                    "{ray:?} {h:?} exit {t_exit}"
                ),
                None => {
                    let p = ray.at(t_exit);
                    // Leaving through the open front (z = 1) is fine, also exactly at its
                    // rim (rays grazing past a wall's front edge); through a wall it is a leak.
                    let through_front =
                        open_front && ((axis == 2 && sign > 0.0) || p.z >= 1.0 - 1e-5);
                    assert!(through_front, "ray escaped the room: {ray:?} exit {p}");
                    escaped += 1;
                }
            }
        }
        if !open_front {
            assert_eq!(escaped, 0);
        } else {
            // The Cornell room is open towards the camera (+z): about a sixth of the rays leave.
            assert!(escaped > n / 20 && escaped < n / 3, "{escaped}");
        }
    }
}

#[test]
fn box_edges_are_watertight() {
    let mut r = rng("box_edges_are_watertight");
    let s = load("cornell_box.toml");
    let bvh = s.bvh();
    for name in ["large box", "small box"] {
        let o = object(&s, name);
        let ObjectShape::Box { transform } = o.shape else {
            panic!()
        };
        let map = |p: DVec3| {
            let row = |m: &[f64; 4]| m[0] * p.x + m[1] * p.y + m[2] * p.z + m[3];
            v(row(&transform[0]), row(&transform[1]), row(&transform[2]))
        };
        for _ in 0..20_000 {
            // A random point on one of the 12 edges of the cube, mapped into the room.
            let mut e = [0.0f64; 3];
            let a = r.random_range(0..3usize);
            for (k, c) in e.iter_mut().enumerate() {
                *c = if k == a {
                    r.random_range(-1.0..1.0)
                } else if r.random::<bool>() {
                    1.0
                } else {
                    -1.0
                };
            }
            let target = map(DVec3::from_array(e)).as_vec3();
            let origin = rand_in(&mut r, -0.99, 0.99);
            if box_entry(&transform, origin.as_dvec3(), (target - origin).as_dvec3()).is_none() {
                continue; // origin inside the box
            }
            let ray = Ray::new(origin, target - origin);
            let h = bvh.intersect(&ray, 0.0, f32::INFINITY);
            // Either something is in front of the edge, or the box is hit at the edge.
            assert!(
                h.is_some_and(|h| h.t <= 1.0 + 1e-4),
                "{name}: ray through the edge at {target} missed: {ray:?} {h:?}"
            );
        }
    }
}

#[test]
fn mangled_files_give_errors_not_panics() {
    let mut r = rng("mangled_files_give_errors_not_panics");
    let base = std::fs::read_to_string(scenes_dir().join("cornell_box.toml")).unwrap_or_default();
    assert!(scene::parse(&base, "cornell_box.toml").is_ok());
    for text in ["", "camera = 1", "[camera]\nposition = [0, 0, 1]"] {
        let e = scene::parse(text, "x.toml").err();
        assert!(
            e.as_ref().is_some_and(|e| e.key.starts_with("camera")),
            "{e:?}"
        );
    }
    let pieces = [
        "=",
        "[",
        "]",
        "\"",
        "nan",
        "-1",
        "0",
        "1e400",
        "[[geometry]]",
        ",",
        "\n",
        "{",
        "}",
        "#",
        "type = \"box\"",
        "inf",
    ];
    let mut failures = 0;
    for _ in 0..3000 {
        let mut text: Vec<char> = base.chars().collect();
        for _ in 0..r.random_range(1..4) {
            let at = r.random_range(0..text.len());
            match r.random_range(0..3) {
                0 => {
                    let end = (at + r.random_range(1..8)).min(text.len());
                    text.drain(at..end);
                }
                1 => {
                    let p = pieces[r.random_range(0..pieces.len())];
                    text.splice(at..at, p.chars());
                }
                _ => {
                    let b = r.random_range(0..text.len());
                    text.swap(at, b);
                }
            }
        }
        let text: String = text.into_iter().collect();
        if let Err(e) = scene::parse(&text, "mangled.toml") {
            failures += 1;
            let shown = e.to_string();
            assert!(shown.starts_with("mangled.toml"), "{shown}");
        }
    }
    assert!(failures > 1000, "{failures}");
}

/// `[run]` overrides (`pmsim render --set`, `pmsim sweep`) go through the normal validation:
/// errors name the key; a malformed override names itself.
#[test]
fn run_overrides_are_validated_and_named() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/cornell_box.toml");
    let load = |o: &[&str]| {
        let o: Vec<String> = o.iter().map(|s| s.to_string()).collect();
        pm_model::scene::load_with_run_overrides(&path, &o)
    };
    let s = load(&["k=7", "irradiance_cache=false", "reorder=none"]).unwrap();
    assert_eq!(s.run().k, 7);
    assert!(!s.run().irradiance_cache);
    assert_eq!(s.run().reorder, pm_model::scene::Reorder::None);
    let e = load(&["bogus_key=1"]).unwrap_err();
    assert!(e.to_string().contains("bogus_key"), "{e}");
    let e = load(&["k=0"]).unwrap_err();
    assert_eq!(e.key, "run.k", "{e}");
    let e = load(&["eps_max=-1"]).unwrap_err();
    assert_eq!(e.key, "run.eps_max", "{e}");
    for bad in ["no_equals_sign", "=3", "k="] {
        let e = load(&[bad]).unwrap_err();
        assert!(e.to_string().contains(bad), "{bad}: {e}");
    }
}
