use super::*;
use std::fs;

/// A closed box as an AC3D object: `lo`..`hi`, in the file's units.
fn ac_box(lo: [f32; 3], hi: [f32; 3]) -> String {
    let mut s = String::from("AC3Db\nMATERIAL \"m\" rgb 1 1 1 trans 0\nOBJECT world\nkids 1\n");
    s += "OBJECT poly\nname \"box\"\nnumvert 8\n";
    for i in 0..8 {
        let p = [0, 1, 2].map(|a| if i >> a & 1 == 1 { hi[a] } else { lo[a] });
        s += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    s += "numsurf 6\n";
    for q in quads {
        s += &format!(
            "SURF 0x10\nmat 0\nrefs 4\n{} 0 0\n{} 0 0\n{} 0 0\n{} 0 0\n",
            q[0], q[1], q[2], q[3]
        );
    }
    s + "kids 0\n"
}

fn write(path: &Path, bytes: &[u8]) {
    fs::create_dir_all(path.parent().unwrap()).unwrap();
    fs::write(path, bytes).unwrap();
}

#[test]
fn standardise_turns_scales_and_stands_on_the_floor() {
    // A Trigger Rally-style car: x right, y forward, z up; 2 wide, 4 long, 1 high, its
    // nose (the narrow end) towards +y.
    let mut m = Mesh::new();
    for p in [
        [-1.0, -2.0, 5.0],
        [1.0, -2.0, 5.0],
        [0.0, 2.0, 6.0],
        [0.0, -2.0, 6.0],
    ] {
        m.push_vertex(p);
    }
    m.push_vertex([50.0, 50.0, 50.0]); // unused: dropped, not in the box
    m.push_triangle(0, 1, 2);
    m.push_triangle(0, 2, 3);
    let p = Package::TriggerRally;
    let s = standardise(m, 0.5, |q| p.to_library(q)).unwrap();
    assert_eq!(s.vertex_count(), 4);
    let (lo, hi) = s.bounds().unwrap();
    let size = [0, 1, 2].map(|a| hi[a] - lo[a]);
    assert_eq!(
        size,
        [1.0, 0.5, 2.0],
        "width x, height y, length z, in metres"
    );
    assert_eq!(lo[1], 0.0, "stands on y = 0");
    assert_eq!(
        (lo[0] + hi[0], lo[2] + hi[2]),
        (0.0, 0.0),
        "centred in x and z"
    );
    // The nose vertex (source +y) is now at +z.
    assert_eq!(s.positions[2][2], hi[2]);
    // 0 A.D.'s bow is at -z: a half turn about y puts it at +z.
    assert_eq!(
        Package::ZeroAd.to_library([1.0, 2.0, -3.0]),
        [-1.0, 2.0, 3.0]
    );

    let flat = {
        let mut f = Mesh::new();
        for p in [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]] {
            f.push_vertex(p);
        }
        f.push_triangle(0, 1, 2);
        f
    };
    let e = standardise(flat, 1.0, |q| q).unwrap_err().to_string();
    assert!(e.contains("flat along y"), "{e}");
    assert!(
        standardise(Mesh::new(), 1.0, |q| q)
            .unwrap_err()
            .to_string()
            .contains("no faces")
    );
}

const MAP: &str = "# test table\n\
crrcsim:glider\tairplane\ta glider\n\
crrcsim:glider_copy\tairplane\tthe same file again\n\
crrcsim:heli\t-\thelicopter (not an airplane)\n\
trigger-rally:kart_wrc\tcar\ta rally car\n\
0ad:structures/civ/ship\tboat\ta ship\n\
0ad:structures/civ/dock\t-\tdock\n";

/// Fake packages in the games' layouts: CRRCSim (feet), Trigger Rally, 0 A.D.
fn fake_packages(root: &Path) {
    let objects = root.join("crrc/usr/share/games/crrcsim/objects");
    // A 10 × 1 × 4 ft glider, the same file under a second name, a helicopter and an
    // unlisted model.
    let glider = ac_box([-5.0, -0.5, -3.0], [5.0, 0.5, 1.0]);
    write(&objects.join("glider.ac"), glider.as_bytes());
    write(&objects.join("glider_copy.ac"), glider.as_bytes());
    write(
        &objects.join("heli.ac"),
        ac_box([0.0; 3], [1.0; 3]).as_bytes(),
    );
    write(
        &objects.join("newplane.ac"),
        ac_box([0.0; 3], [2.0; 3]).as_bytes(),
    );
    let rally = root.join("rally/vehicles/kart_wrc");
    write(
        &rally.join("kart_wrc.vehicle"),
        br#"<vehicle name="Kart" type="car"><genparams wheelmodel="w.obj"/>
<part model="b.obj" scale="0.01"><wheel pos="0.8, 1.2, 0" radius="0.3"/>
<wheel pos="-0.8, -1.2, 0" radius="0.3"/></part></vehicle>"#,
    );
    write(
        &rally.join("b.obj"),
        b"v -80 -200 0\nv 80 -200 0\nv 80 200 0\nv -80 200 120\nf 1 2 3\nf 1 3 4\n",
    );
    write(
        &rally.join("w.obj"),
        b"v -5 -10 -10\nv 5 10 10\nv 5 -10 10\nf 1 2 3\n",
    );
    let zero = root.join("zero/art");
    let ship_pmd = super::pmd::tests::pmd(
        &[
            [-2.0, 0.0, -10.0],
            [2.0, 0.0, 8.0],
            [0.0, 5.0, 8.0],
            [0.0, -1.0, 0.0],
        ],
        &[[0, 1, 2], [0, 2, 3]],
    );
    write(
        &zero.join("meshes/structural/ship.dae.cached.pmd"),
        &ship_pmd,
    );
    write(
        &zero.join("actors/structures/civ/ship.xml"),
        b"<actor><float/><group><variant><mesh>structural/ship.dae</mesh></variant></group></actor>",
    );
    write(
        &zero.join("actors/structures/civ/dock.xml"),
        b"<actor><float/><group><variant><mesh>structural/dock.dae</mesh></variant></group></actor>",
    );
    // Not floating and not listed: not offered.
    write(
        &zero.join("actors/structures/civ/house.xml"),
        b"<actor><group><variant><mesh>structural/house.dae</mesh></variant></group></actor>",
    );
}

#[test]
fn imports_maps_reports_and_joins_a_furniture_library() {
    let dir = tempfile::tempdir().unwrap();
    let r = dir.path();
    fake_packages(r);
    let mut sources = Vec::new();
    for p in ["crrc", "rally", "zero"] {
        sources.extend(find_sources(&r.join(p)).unwrap());
    }
    assert_eq!(
        sources.iter().map(|s| s.package).collect::<Vec<_>>(),
        Package::ALL
    );
    // A furniture library already there: its models stay.
    let lib = r.join("lib");
    write(
        &lib.join("chair/eTeks-chair.obj"),
        b"v 0 0 0\nv 1 0 0\nv 0 1 1\nf 1 2 3\n",
    );
    SplitFile::new([(
        "chair".to_string(),
        "eTeks-chair".to_string(),
        Some("eTeks#chair".to_string()),
    )])
    .save(&lib)
    .unwrap();
    let map = CatalogMap::parse(MAP).unwrap();
    let report = import_vehicles(&mut sources, &map, &lib, false).unwrap();

    let by_id = |id: &str| report.entries.iter().find(|e| e.source_id == id).unwrap();
    assert_eq!(
        by_id("crrcsim:glider").model.as_deref(),
        Some("crrcsim-glider")
    );
    let size = by_id("crrcsim:glider").size_m.unwrap();
    assert!(
        (size[0] - 3.048).abs() < 1e-4 && (size[2] - 1.2192).abs() < 1e-4,
        "{size:?}"
    );
    assert!(
        by_id("crrcsim:glider_copy")
            .left_out
            .as_deref()
            .unwrap()
            .contains("same geometry as crrcsim:glider")
    );
    assert_eq!(
        by_id("crrcsim:heli").left_out.as_deref(),
        Some("mapped to none: helicopter (not an airplane)")
    );
    // An unmapped id is left out and reported.
    assert_eq!(
        by_id("crrcsim:newplane").left_out.as_deref(),
        Some(NOT_IN_MAP)
    );
    assert_eq!(
        report
            .unmapped()
            .map(|e| e.source_id.as_str())
            .collect::<Vec<_>>(),
        ["crrcsim:newplane"]
    );
    let car = by_id("trigger-rally:kart_wrc");
    assert_eq!(car.name, "Kart");
    // Body 1.6 m wide and 4 m long, the wheels 0.15 out on each side and 0.3 below its
    // origin (the floor).
    let s = car.size_m.unwrap();
    assert!(
        (s[0] - 1.9).abs() < 1e-4 && (s[2] - 4.0).abs() < 1e-4 && (s[1] - 1.5).abs() < 1e-4,
        "{s:?}"
    );
    assert_eq!(
        by_id("0ad:structures/civ/ship").model.as_deref(),
        Some("0ad-structures-civ-ship")
    );
    assert!(
        by_id("0ad:structures/civ/dock")
            .left_out
            .as_deref()
            .unwrap()
            .starts_with("mapped to none")
    );
    assert!(
        report
            .entries
            .iter()
            .all(|e| e.source_id != "0ad:structures/civ/house")
    );
    // The ship's bow (source -z) is at +z, and the files are where the library reads them.
    let ship = crate::mesh::io::load_mesh(lib.join("boat/0ad-structures-civ-ship.obj")).unwrap();
    let (lo, hi) = ship.bounds().unwrap();
    assert_eq!((lo[1], hi[2] - lo[2]), (0.0, 18.0));
    assert_eq!(ship.positions[0][2], hi[2], "the narrow bow vertex");
    let split = SplitFile::load(&lib).unwrap().unwrap();
    let listed: Vec<(&str, &str)> = split
        .models
        .iter()
        .map(|m| (m.class.as_str(), m.model.as_str()))
        .collect();
    assert_eq!(
        listed,
        [
            ("airplane", "crrcsim-glider"),
            ("boat", "0ad-structures-civ-ship"),
            ("car", "trigger-rally-kart_wrc"),
            ("chair", "eTeks-chair")
        ]
    );
    let libr = crate::sources::library::MeshLibrary::open(&lib).unwrap();
    assert_eq!(libr.classes(), ["airplane", "boat", "car", "chair"]);
    assert!(lib.join(REPORT_FILE).is_file());
    let json: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(lib.join(REPORT_FILE)).unwrap()).unwrap();
    assert_eq!(json["packages"][2]["debian"], "0ad-data");
    assert!(
        json["packages"][0]["licence"]
            .as_str()
            .unwrap()
            .contains("GPL-2")
    );

    // Again: refused without --replace; with it, the vehicles are made again and the
    // furniture stays.
    let e = import_vehicles(&mut sources, &map, &lib, false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--replace"), "{e}");
    let again = import_vehicles(&mut sources[..1], &map, &lib, true).unwrap();
    assert_eq!(again.imported().count(), 1);
    assert!(!lib.join("car/trigger-rally-kart_wrc.obj").exists());
    let split = SplitFile::load(&lib).unwrap().unwrap();
    assert_eq!(split.models.len(), 2);
    assert!(lib.join("chair/eTeks-chair.obj").is_file());

    // A folder that is neither empty nor a library is refused.
    write(&r.join("junk/notes.txt"), b"x");
    let e = import_vehicles(&mut sources[..1], &map, &r.join("junk"), false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("split.json"), "{e}");
    let e = format!("{:#}", find_sources(&r.join("junk")).err().unwrap());
    assert!(e.contains("none of the packages"), "{e}");
}

#[test]
fn the_committed_table_parses_and_names_only_known_packages() {
    let map = CatalogMap::parse(DEFAULT_MAP).unwrap();
    assert!(map.len() > 80);
    for prefix in ["crrcsim:", "trigger-rally:", "0ad:"] {
        assert!(!map.ids_with_prefix(prefix).is_empty(), "{prefix}");
    }
    let known: usize = ["crrcsim:", "trigger-rally:", "0ad:"]
        .iter()
        .map(|p| map.ids_with_prefix(p).len())
        .sum();
    assert_eq!(
        known,
        map.len(),
        "every id belongs to one of the three packages"
    );
    assert_eq!(map.lookup("crrcsim:sport"), Some(Some("airplane")));
    assert_eq!(map.lookup("crrcsim:heli"), Some(None));
}

#[test]
fn reads_the_games_zip_archives_as_packaged() {
    // Trigger Rally's data.zip at its package path, with the car of `fake_packages`.
    let dir = tempfile::tempdir().unwrap();
    let r = dir.path();
    fake_packages(r);
    let zip_path = r.join("pkg/usr/share/games/trigger-rally/data.zip");
    fs::create_dir_all(zip_path.parent().unwrap()).unwrap();
    {
        use std::io::Write;
        let mut z = zip::ZipWriter::new(fs::File::create(&zip_path).unwrap());
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated);
        z.add_directory("vehicles/kart_wrc/", opts).unwrap();
        for f in ["kart_wrc.vehicle", "b.obj", "w.obj"] {
            z.start_file(format!("vehicles/kart_wrc/{f}"), opts)
                .unwrap();
            z.write_all(&fs::read(r.join("rally/vehicles/kart_wrc").join(f)).unwrap())
                .unwrap();
        }
        z.start_file("textures/x.png", opts).unwrap();
        z.finish().unwrap();
    }
    let mut from_pkg = find_sources(&r.join("pkg")).unwrap();
    assert_eq!(from_pkg.len(), 1);
    assert_eq!(from_pkg[0].package, Package::TriggerRally);
    let mut from_file = find_sources(&zip_path).unwrap();
    let list = candidates(&mut from_file[0], &[]).unwrap();
    assert_eq!(list.len(), 1);
    assert_eq!(list[0].path, "vehicles/kart_wrc/kart_wrc.vehicle");
    let map = CatalogMap::parse(MAP).unwrap();
    let report = import_vehicles(&mut from_pkg, &map, &r.join("lib"), false).unwrap();
    assert_eq!(report.imported().count(), 1);
    assert!(r.join("lib/car/trigger-rally-kart_wrc.obj").is_file());
    let e = format!(
        "{:#}",
        find_sources(&r.join("rally/vehicles/kart_wrc/b.obj"))
            .err()
            .unwrap()
    );
    assert!(e.contains("data.zip"), "{e}");
}
