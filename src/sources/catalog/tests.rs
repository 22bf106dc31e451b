//! Tests of the catalog importer: the properties syntax, entries, the mapping table,
//! placing, and whole imports of small made-up catalogs (folders and zip archives).

use std::fs;

use super::entries::archive_path;
use super::*;
use crate::sources::library::MeshLibrary;

#[test]
fn two_vertex_faces_are_left_out_and_counted() {
    let obj = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\nf 1 2 3\nf 2 3\r\n";
    let (clean, n) = drop_short_faces(obj);
    assert_eq!(n, 2);
    let m = parse_obj(&clean).unwrap();
    assert_eq!(m.triangle_count(), 1);
    let whole = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    assert_eq!(
        drop_short_faces(whole),
        (std::borrow::Cow::Borrowed(&whole[..]), 0)
    );
    assert!(
        parse_obj(obj).is_err(),
        "the plain reader still refuses them"
    );
}

#[test]
fn properties_syntax() {
    let text = b"# comment\n! also\nid#1=eTeks#chair\nname#1 = Chaise \\\n   longue\nkey:v\n\
                 esc=a\\tb\\u00e9\\\\\nlatin=caf\xe9\nspaced key2\n  \nempty=\n";
    let p = parse_properties(text);
    assert_eq!(p["id#1"], "eTeks#chair");
    assert_eq!(p["name#1"], "Chaise longue");
    assert_eq!(p["key"], "v");
    assert_eq!(p["esc"], "a\tb\u{e9}\\");
    assert_eq!(p["latin"], "caf\u{e9}");
    assert_eq!(p["spaced"], "key2");
    assert_eq!(p["empty"], "");
    assert_eq!(p.len(), 7);
}

#[test]
fn entries_need_their_fields_and_errors_name_them() {
    let ok = "id#3=a#b\nname#3=B\nmodel#3=/x/b.obj\nwidth#3=10\ndepth#3=20\nheight#3=30\n\
              modelRotation#3=1 0 0 0 0 1 0 -1 0\n";
    let e = catalog_entries(&parse_properties(ok.as_bytes())).unwrap();
    assert_eq!(e.len(), 1);
    assert_eq!(e[0].model, "x/b.obj");
    assert_eq!(e[0].rotation.unwrap()[2], [0.0, -1.0, 0.0]);
    let err = |t: &str| {
        format!(
            "{:#}",
            catalog_entries(&parse_properties(t.as_bytes())).unwrap_err()
        )
    };
    assert!(err(&ok.replace("width#3=10", "width#3=ten")).contains("width#3"));
    assert!(err(&ok.replace("depth#3=20", "depth#3=-2")).contains("depth#3"));
    assert!(err(&ok.replace("model#3=/x/b.obj\n", "")).contains("model#3 is missing"));
    assert!(err(&ok.replace("0 -1 0", "0 -1")).contains("modelRotation#3"));
    assert_eq!(archive_path("jar:file:/a.jar!/dir/m.obj"), "dir/m.obj");
    assert_eq!(
        model_id("Blend Swap CC-0#oakChair"),
        "Blend-Swap-CC-0-oakChair"
    );
    assert_eq!(model_id("eTeks#chair"), "eTeks-chair");
}

#[test]
fn map_table_parses_and_rejects_bad_lines() {
    let m = CatalogMap::parse("# c\nA#1\tchair\tA chair\nA#2\t-\tbat\n\n").unwrap();
    assert_eq!(m.lookup("A#1"), Some(Some("chair")));
    assert_eq!(m.lookup("A#2"), Some(None));
    assert_eq!(m.lookup("A#3"), None);
    assert!(
        CatalogMap::parse("A\tstool\n")
            .unwrap_err()
            .to_string()
            .contains("line 1")
    );
    assert!(
        CatalogMap::parse("A\tchair\nA\tlamp\n")
            .unwrap_err()
            .to_string()
            .contains("twice")
    );
    assert!(CatalogMap::parse("A chair\n").is_err());
}

#[test]
fn committed_map_is_valid_and_reviewed_cases_hold() {
    let m = CatalogMap::default_map();
    assert!(m.len() >= 275, "{}", m.len());
    assert_eq!(m.lookup("Blend Swap CC-0#desklamp"), Some(Some("lamp")));
    assert_eq!(m.lookup("Blend Swap CC-0#tennisRacket"), Some(None));
    assert_eq!(m.lookup("eTeks#chair"), Some(Some("chair")));
    assert_eq!(m.lookup("eTeks#bed140x190"), Some(None));
    assert_eq!(
        m.lookup("Blend Swap CC-0#cartoon_biplane"),
        Some(Some("airplane"))
    );
    // Only the two allowed catalogs are in it.
    for line in DEFAULT_MAP
        .lines()
        .filter(|l| !l.starts_with('#') && !l.is_empty())
    {
        let id = line.split('\t').next().unwrap();
        assert!(
            id.starts_with("eTeks#") || id.starts_with("Blend Swap CC-0#"),
            "{id}"
        );
    }
}

// A box 2 × 1 × 4 (x, y, z) with an extra marker vertex pair making a thin
// triangle at +z (the model's "front" before rotation), as quads, with groups,
// materials, texture coordinates and a negative index.
const BOX: &str = "mtllib box.mtl\no box\ng body\nusemtl wood\n\
    v 0 0 0\nv 2 0 0\nv 2 1 0\nv 0 1 0\nv 0 0 4\nv 2 0 4\nv 2 1 4\nv 0 1 4\n\
    vt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\n\
    f 1/1 4/2 3/3 2/1\nf 5 6 7 8\nf 1 2 6 5\nf 4 8 7 3\nf 1 5 8 4\ns 1\nf -7 -6 -2 -3\n\
    v 99 99 99\n";

fn write(path: &Path, bytes: &[u8]) {
    fs::create_dir_all(path.parent().unwrap()).unwrap();
    fs::write(path, bytes).unwrap();
}

const CATALOG: &str = "id=Test#catalog\n\
    id#1=T#chair\nname#1=Chair\ncategory#1=Living room\nmodel#1=/models/box.obj\n\
    width#1=50\ndepth#1=40\nheight#1=90\nmodelRotation#1=0 0 1 0 1 0 -1 0 0\n\
    id#2=T#bat\nname#2=Table tennis bat\nmodel#2=/models/box.obj\nwidth#2=15\ndepth#2=1\nheight#2=25\n\
    id#3=T#new\nname#3=New thing\nmodel#3=/models/box.obj\nwidth#3=1\ndepth#3=1\nheight#3=1\n\
    id#4=T#broken\nname#4=Broken lamp\nmodel#4=/models/missing.obj\nwidth#4=1\ndepth#4=1\nheight#4=1\n";
const MAP: &str = "T#chair\tchair\tChair\nT#bat\t-\tTable tennis bat\nT#broken\tlamp\tBroken\nZ#sofa\tsofa\tZip sofa\n";

#[test]
fn imports_a_tiny_catalog_from_a_folder_and_a_zip() {
    let dir = tempfile::tempdir().unwrap();
    let cat = dir.path().join("cat");
    write(&cat.join(SH3F_CATALOG), CATALOG.as_bytes());
    write(&cat.join("models/box.obj"), BOX.as_bytes());
    // The same box in a zipped pack, as a sofa.
    let sh3f = dir.path().join("BlendSwap-CC-0.sh3f");
    {
        use std::io::Write;
        let mut z = zip::ZipWriter::new(fs::File::create(&sh3f).unwrap());
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored);
        z.start_file(SH3F_CATALOG, opts).unwrap();
        z.write_all(
            b"id#1=Z#sofa\nname#1=Sofa\nmodel#1=/m/box.obj\nwidth#1=200\ndepth#1=90\nheight#1=80\n",
        )
        .unwrap();
        z.start_file("m/box.obj", opts).unwrap();
        z.write_all(BOX.as_bytes()).unwrap();
        z.finish().unwrap();
    }
    let mut sources = find_sources(&cat).unwrap();
    sources.extend(find_sources(&sh3f).unwrap());
    assert_eq!(sources.len(), 2);
    let out = dir.path().join("lib");
    let map = CatalogMap::parse(MAP).unwrap();
    let report = import_catalogs(&sources, &map, &out, false).unwrap();

    let imported: Vec<(&str, &str)> = report
        .imported()
        .map(|e| (e.class.as_deref().unwrap(), e.model.as_deref().unwrap()))
        .collect();
    assert_eq!(imported, [("chair", "T-chair"), ("sofa", "Z-sofa")]);
    assert_eq!(
        report
            .unmapped()
            .map(|e| e.catalog_id.as_str())
            .collect::<Vec<_>>(),
        ["T#new"]
    );
    let failed: Vec<&EntryReport> = report.failed().collect();
    assert_eq!(failed.len(), 1);
    assert!(failed[0].left_out.as_ref().unwrap().contains("missing.obj"));
    let bat = report
        .entries
        .iter()
        .find(|e| e.catalog_id == "T#bat")
        .unwrap();
    assert_eq!(bat.left_out.as_deref(), Some(MAPPED_TO_NONE));

    // The chair: rotated (z → -x), sized 0.5 × 0.9 × 0.4 m, on the floor, centred;
    // the stray vertex is gone and the box's 6 quads are 12 triangles.
    let chair = parse_obj(&fs::read(out.join("chair/T-chair.obj")).unwrap()).unwrap();
    assert_eq!(chair.triangle_count(), 12);
    assert_eq!(chair.vertex_count(), 8);
    let (lo, hi) = chair.bounds().unwrap();
    for (a, want) in [(0, 0.5f32), (1, 0.9), (2, 0.4)] {
        assert!(
            (hi[a] - lo[a] - want).abs() < 1e-5,
            "axis {a}: {lo:?} {hi:?}"
        );
    }
    assert!(lo[1].abs() < 1e-6 && (lo[0] + hi[0]).abs() < 1e-6 && (lo[2] + hi[2]).abs() < 1e-6);
    // Rotation p' = (z, y, -x): the box's long z side (4) became x, so the source
    // vertex (2, 0, 0) (far +x) ends at -z, and (0, 0, 4) at +x.
    let has = |p: [f32; 3]| {
        chair
            .positions
            .iter()
            .any(|q| (0..3).all(|a| (q[a] - p[a]).abs() < 1e-5))
    };
    assert!(has([0.25, 0.0, 0.2]) && has([-0.25, 0.0, -0.2]));

    // The library reader sees the layout; split.json and catalog.json are written.
    let lib = MeshLibrary::open(&out).unwrap();
    assert_eq!(lib.classes(), ["chair", "sofa"]);
    let split = SplitFile::load(&out).unwrap().unwrap();
    assert_eq!(split.part("chair", "T-chair"), Some(part_of("T-chair")));
    assert_eq!(split.models.len(), 2);
    let json: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("catalog.json")).unwrap()).unwrap();
    assert_eq!(json["entries"].as_array().unwrap().len(), 5);

    // A non-empty output folder is refused unless --replace, which keeps other files.
    let again = import_catalogs(&sources, &map, &out, false).unwrap_err();
    assert!(again.to_string().contains("--replace"), "{again}");
    write(&out.join("notes.txt"), b"keep");
    import_catalogs(&sources[..1], &map, &out, true).unwrap();
    assert!(out.join("notes.txt").is_file() && !out.join("sofa").exists());
}

#[test]
fn sources_are_found_in_an_unpacked_package_and_other_packs_are_ignored() {
    let dir = tempfile::tempdir().unwrap();
    let r = dir.path();
    write(&r.join("usr/share/sweethome3d/sweethome3d.jar"), b"x");
    write(
        &r.join("usr/share/sweethome3d/furniture/BlendSwap-CC-0.sh3f"),
        b"x",
    );
    // A made-up pack name (an empty file): any pack but BlendSwap-CC-0 is skipped.
    let other = format!("Unlisted.{}", "sh3f");
    write(&r.join("usr/share/sweethome3d/furniture").join(other), b"x");
    let s = find_sources(r).unwrap();
    assert_eq!(s.len(), 2);
    assert!(s.iter().all(|s| !s.label().contains("Unlisted")));
    assert!(find_sources(&r.join("usr/share")).is_err());
    let txt = r.join("a.txt");
    write(&txt, b"x");
    assert!(
        find_sources(&txt)
            .unwrap_err()
            .to_string()
            .contains("expected")
    );
    // A file that is not a zip fails when opened, naming it.
    let err = import_catalogs(&s[..1], &CatalogMap::default(), &r.join("o"), false).unwrap_err();
    assert!(format!("{err:#}").contains("sweethome3d.jar"), "{err:#}");
}
