//! Tests of the dataset layout, its validation and the merges.

use super::*;

fn sample() -> Manifest {
    let mut m = Manifest::new(7, 32, vec!["chair".into(), "table".into()]);
    m.splits.train.push(ShapeEntry {
        class: "chair".into(),
        model: "chair_000017".into(),
        df: "train/chair/chair_000017__0__.df".into(),
        df_hi: None,
        scans: vec![
            "train/chair/chair_000017__0__.sdf".into(),
            "train/chair/chair_000017__1__.sdf".into(),
        ],
        ..Default::default()
    });
    m.splits.test.push(ShapeEntry {
        class: "table".into(),
        model: "table_000001".into(),
        df: "test/table/table_000001__0__.df".into(),
        df_hi: Some("test/table/table_000001__0__.128.df".into()),
        scans: vec!["test/table/table_000001__0__.sdf".into()],
        ..Default::default()
    });
    m
}

#[test]
fn parses_the_documented_layout() {
    let text = r#"{"version": 1, "seed": 3, "resolution": 32, "classes": ["chair"],
        "splits": {"train": [{"class": "chair", "model": "chair_000017",
          "df": "train/chair/chair_000017__0__.df",
          "scans": ["train/chair/chair_000017__0__.sdf"]}], "test": []}}"#;
    let m: Manifest = serde_json::from_str(text).unwrap();
    m.validate().unwrap();
    assert_eq!(m.seed, 3);
    assert_eq!(m.split(Split::Train)[0].scans.len(), 1);
    assert_eq!(m.class_index("chair"), Some(0));
    assert_eq!(m.scan_count(Split::Test), 0);
}

#[test]
fn round_trips_through_a_directory() {
    let dir = tempfile::tempdir().unwrap();
    let m = sample();
    m.save(dir.path()).unwrap();
    let back = Manifest::load(dir.path()).unwrap();
    assert_eq!(back, m);
    assert_eq!(back.scan_count(Split::Train), 2);
    assert_eq!(
        resolve(dir.path(), &back.splits.test[0].df),
        dir.path().join("test/table/table_000001__0__.df")
    );
}

#[test]
fn rejects_inconsistent_manifests() {
    let mut m = sample();
    m.splits.train[0].class = "lamp".into();
    assert!(
        m.validate()
            .unwrap_err()
            .to_string()
            .contains("not in the class list")
    );
    let mut m = sample();
    m.splits.test[0].model = "chair_000017".into();
    assert!(m.validate().unwrap_err().to_string().contains("used twice"));
    let mut m = sample();
    m.splits.train[0].scans[0] = "../outside.sdf".into();
    assert!(
        m.validate()
            .unwrap_err()
            .to_string()
            .contains("inside the dataset")
    );
    let mut m = sample();
    m.splits.train[0].df = "/abs/a.df".into();
    assert!(m.validate().is_err());
    let mut m = sample();
    m.version = 2;
    assert!(m.validate().unwrap_err().to_string().contains("version 2"));
    let mut m = sample();
    m.classes.push("chair".into());
    assert!(m.validate().is_err());
    let dir = tempfile::tempdir().unwrap();
    assert!(matches!(
        Manifest::load(dir.path()),
        Err(DatasetError::Io { .. })
    ));
    std::fs::write(dir.path().join(MANIFEST_FILE), "{\"version\": 1}").unwrap();
    let e = Manifest::load(dir.path()).unwrap_err();
    assert!(
        e.to_string().contains("not a valid dataset manifest"),
        "{e}"
    );
}

#[test]
fn merges_datasets_into_one() {
    let root = tempfile::tempdir().unwrap();
    let a = root.path().join("a");
    let b = root.path().join("b");
    for (dir, m) in [(&a, sample()), (&b, sample())] {
        m.save(dir).unwrap();
        for e in m.splits.train.iter().chain(&m.splits.test) {
            for p in std::iter::once(&e.df).chain(&e.df_hi).chain(&e.scans) {
                let f = dir.join(p);
                std::fs::create_dir_all(f.parent().unwrap()).unwrap();
                std::fs::write(&f, format!("{}:{p}", dir.display())).unwrap();
            }
        }
    }
    let mut mb = Manifest::load(&b).unwrap();
    mb.scene.floor = true;
    mb.seed = 9;
    mb.save(&b).unwrap();
    let out = root.path().join("m");
    let (m, r) = merge(&[a.clone(), b.clone()], &out).unwrap();
    assert_eq!(r.renamed, 2, "b's two model ids collide with a's");
    assert_eq!(
        r.linked + r.copied,
        12,
        "3 files per entry, 2 entries per source"
    );
    assert_eq!(m.splits.train.len(), 2);
    assert_eq!(m.splits.test.len(), 2);
    assert_eq!(m.splits.train[1].model, "chair_000017~1");
    assert!(m.scene.floor);
    assert_eq!(m.parts.len(), 2);
    assert_eq!(
        (m.parts[1].seed, m.parts[1].train, m.parts[1].test),
        (9, 1, 1)
    );
    let back = Manifest::load(&out).unwrap();
    assert_eq!(back, m);
    let f = resolve(&out, &back.splits.test[1].scans[0]);
    assert_eq!(
        std::fs::read_to_string(f).unwrap(),
        format!("{}:test/table/table_000001__0__.sdf", b.display())
    );
    // Not into a non-empty folder; sources must agree on the resolution; the class
    // list keeps the first source's order and appends what it lacks.
    assert!(
        merge(&[a.clone()], &out)
            .unwrap_err()
            .to_string()
            .contains("not empty")
    );
    let mut mc = sample();
    mc.classes = vec!["lamp".into(), "table".into(), "chair".into()];
    let c = root.path().join("c");
    mc.save(&c).unwrap();
    for e in mc.splits.train.iter().chain(&mc.splits.test) {
        for p in std::iter::once(&e.df).chain(&e.df_hi).chain(&e.scans) {
            let f = c.join(p);
            std::fs::create_dir_all(f.parent().unwrap()).unwrap();
            std::fs::write(&f, "x").unwrap();
        }
    }
    let (m, _) = merge(&[a.clone(), c.clone()], &root.path().join("m2")).unwrap();
    assert_eq!(m.classes, ["chair", "table", "lamp"]);
    mc.resolution = 64;
    mc.save(&c).unwrap();
    let e = merge(&[a, c], &root.path().join("m3")).unwrap_err();
    assert!(e.to_string().contains("resolution 64"), "{e}");
}
