//! Tests of the shape database: quantisation, level coding, the file checks, k-NN, and
//! real builds with the committed classifier.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use super::format::{self, LevelLayout, TRUNCATED};
use super::*;
use crate::conventions::{CLASSES, TRUNCATION, voxel_center};
use crate::model::ClassifierModel;
use crate::rng::Rng;

// ---------------------------------------------------------------------------------
// Helpers

/// The exact DF of a sphere (centre and radius in object-frame units) at `dim`³.
fn sphere_df(dim: usize, centre: [f32; 3], radius: f32) -> Grid<f32> {
    let mut g = Grid::cube(dim, 0.0f32);
    let scale = dim as f32 / 32.0;
    for z in 0..dim {
        for y in 0..dim {
            for x in 0..dim {
                let c = voxel_center(dim, x, y, z);
                let d = ((c[0] - centre[0]).powi(2)
                    + (c[1] - centre[1]).powi(2)
                    + (c[2] - centre[2]).powi(2))
                .sqrt();
                *g.get_mut(x, y, z) = ((d - radius).abs() * scale).min(TRUNCATION);
            }
        }
    }
    g
}

fn sphere_pyramid(centre: [f32; 3], radius: f32) -> Pyramid {
    Pyramid::new(LEVELS.map(|d| sphere_df(d, centre, radius))).unwrap()
}

fn random_unit(rng: &mut Rng, dim: usize) -> Vec<f32> {
    let v: Vec<f32> = (0..dim).map(|_| rng.normal()).collect();
    let n = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    v.into_iter().map(|x| x / n).collect()
}

const SYN_DIM: usize = 16;

fn syn_meta() -> DbMeta {
    DbMeta {
        seed: 7,
        per_class: 2,
        classes: vec!["ball".into(), "bubble".into()],
        source: DbSource::Custom {
            description: "analytic spheres".into(),
        },
        classifier_fingerprint: 0x0123_4567_89ab_cdef,
        embedding_dim: SYN_DIM,
    }
}

/// Three analytic sphere shapes with random 16-d embeddings.
fn syn_records() -> Vec<ShapeRecord> {
    let mut rng = Rng::new(42);
    [
        ("ball_a", "ball", [16.0, 16.0, 16.0], 9.0),
        ("ball_b", "ball", [12.0, 15.0, 18.0], 5.5),
        ("bubble_a", "bubble", [20.0, 14.0, 13.0], 7.25),
    ]
    .into_iter()
    .map(|(id, class, c, r)| ShapeRecord {
        id: id.into(),
        class: class.into(),
        pyramid: sphere_pyramid(c, r),
        embedding: random_unit(&mut rng, SYN_DIM),
    })
    .collect()
}

/// A synthetic database written once per test process; tests copy it before damaging it.
fn syn_db() -> &'static (tempfile::TempDir, Vec<ShapeRecord>) {
    static DB: OnceLock<(tempfile::TempDir, Vec<ShapeRecord>)> = OnceLock::new();
    DB.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let recs = syn_records();
        let mut w = DatabaseWriter::create(dir.path(), syn_meta()).unwrap();
        for r in &recs {
            w.push(r).unwrap();
        }
        w.finish().unwrap();
        (dir, recs)
    })
}

/// A fresh copy of the synthetic database.
fn syn_copy() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    for f in [DATA_FILE, MANIFEST_FILE] {
        std::fs::copy(syn_db().0.path().join(f), d.path().join(f)).unwrap();
    }
    d
}

fn read_bin(dir: &Path) -> Vec<u8> {
    std::fs::read(dir.join(DATA_FILE)).unwrap()
}

fn write_bin(dir: &Path, bytes: &[u8]) {
    std::fs::write(dir.join(DATA_FILE), bytes).unwrap();
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().unwrap())
}

/// Recomputes the metadata checksum of damaged bytes (in the file and the manifest), so
/// that the structural checks behind it are what a test exercises.
fn reseal(dir: &Path, b: &mut [u8]) {
    let names = (u64_at(b, 88) as usize, u64_at(b, 96) as usize);
    let emb = u64_at(b, 104) as usize;
    let idx = u64_at(b, 112) as usize;
    if names.0 + names.1 > b.len()
        || emb > b.len()
        || idx > b.len()
        || names.0 + names.1 > emb
        || emb > idx
    {
        return;
    }
    let head: [u8; format::HEADER_LEN] = b[..format::HEADER_LEN].try_into().unwrap();
    let sum = Header::compute_checksum(
        &head,
        &b[names.0..names.0 + names.1],
        &b[emb..idx],
        &b[idx..],
    );
    b[128..136].copy_from_slice(&sum.to_le_bytes());
    let mpath = dir.join(MANIFEST_FILE);
    let mut info: DbInfo = serde_json::from_str(&std::fs::read_to_string(&mpath).unwrap()).unwrap();
    info.meta_checksum = sum;
    std::fs::write(&mpath, serde_json::to_string(&info).unwrap()).unwrap();
}

/// Opens `dir`, expecting an error whose message names `file` and contains `what`.
fn expect_open_error(dir: &Path, file: &str, what: &str) -> DatabaseError {
    let e = Database::open(dir).expect_err("damaged database opened");
    let msg = e.to_string();
    let path = dir.join(file).display().to_string();
    assert!(msg.contains(&path), "error does not name {path}: {msg}");
    assert!(msg.contains(what), "error does not say {what:?}: {msg}");
    e
}

fn max_abs_diff(a: &Grid<f32>, b: &Grid<f32>) -> f32 {
    assert_eq!(a.dims(), b.dims());
    a.data()
        .iter()
        .zip(b.data())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

// ---------------------------------------------------------------------------------
// Quantisation, level coding, hashes

#[test]
fn quantisation_round_trip_is_within_half_a_step() {
    let mut rng = Rng::new(3);
    let mut worst = 0.0f32;
    let values = (0..=30_000)
        .map(|i| i as f32 * 3.0 / 30_000.0)
        .chain((0..10_000).map(|_| rng.range(0.0, 3.0)));
    for v in values {
        let c = format::quantize(v);
        let back = format::dequantize(c).expect("written codes decode");
        worst = worst.max((back - v).abs());
    }
    assert!(worst <= 1.0 / 128.0 + 1e-6, "worst error {worst}");
    assert!(
        worst > 1.0 / 128.0 - 1e-3,
        "the test should reach the bound: {worst}"
    );
    assert_eq!(format::quantize(0.0), 0);
    assert_eq!(format::quantize(1.0), 64);
    assert_eq!(format::quantize(2.99), 191);
    assert_eq!(format::quantize(2.995), TRUNCATED);
    assert_eq!(format::quantize(3.0), TRUNCATED);
    assert_eq!(format::quantize(7.0), TRUNCATED);
    assert_eq!(format::dequantize(TRUNCATED), Some(3.0));
    assert_eq!(format::dequantize(191), Some(191.0 / 64.0));
    for c in 192..=254u8 {
        assert_eq!(format::dequantize(c), None, "code {c}");
    }
}

#[test]
fn levels_round_trip_dense_and_bricked() {
    let g = sphere_df(64, [15.0, 17.0, 16.5], 8.0);
    for brick in [0, 4, 8, 16] {
        let layout = LevelLayout { dim: 64, brick };
        let (blob, bricks) = format::encode_level(&g, layout);
        assert_eq!(blob.len(), layout.blob_len(bricks as usize));
        let back = format::decode_level(&blob, layout, bricks).unwrap();
        assert!(
            max_abs_diff(&g, &back) <= 1.0 / 128.0 + 1e-6,
            "brick {brick}"
        );
        if let Some(nb) = 64usize.checked_div(brick) {
            // Exactly the bricks that hold a non-truncated voxel are stored.
            let mut want = 0;
            for bz in 0..nb {
                for by in 0..nb {
                    for bx in 0..nb {
                        let any = (0..brick).any(|z| {
                            (0..brick).any(|y| {
                                (0..brick).any(|x| {
                                    format::quantize(*g.get(
                                        bx * brick + x,
                                        by * brick + y,
                                        bz * brick + z,
                                    )) != TRUNCATED
                                })
                            })
                        });
                        want += any as u32;
                    }
                }
            }
            assert_eq!(bricks, want, "brick {brick}");
            assert!(bricks > 0 && (bricks as usize) < layout.brick_count());
        }
    }
    // An all-truncated level is just its bitmap.
    let empty = Grid::cube(128, TRUNCATION);
    let layout = LevelLayout { dim: 128, brick: 8 };
    let (blob, bricks) = format::encode_level(&empty, layout);
    assert_eq!((blob.len(), bricks), (4096 / 8, 0));
    assert_eq!(format::decode_level(&blob, layout, 0).unwrap(), empty);
}

#[test]
fn level_decoding_rejects_bad_codes_and_bitmaps() {
    let g = sphere_df(64, [16.0; 3], 6.0);
    let layout = LevelLayout { dim: 64, brick: 8 };
    let (mut blob, bricks) = format::encode_level(&g, layout);
    // The bitmap claims one brick too few.
    let e = format::decode_level(&blob, layout, bricks - 1).unwrap_err();
    assert!(e.to_string().contains("bytes"), "{e}");
    let first_set = blob.iter().position(|&b| b != 0).unwrap();
    let saved = blob[first_set];
    blob[first_set] &= blob[first_set] - 1; // clear the lowest set bit
    let e = format::decode_level(&blob, layout, bricks).unwrap_err();
    assert!(e.to_string().contains("bitmap"), "{e}");
    blob[first_set] = saved;
    let last = blob.len() - 1;
    blob[last] = 200;
    let e = format::decode_level(&blob, layout, bricks).unwrap_err();
    assert!(e.to_string().contains("unused code 200"), "{e}");
    let dense = LevelLayout { dim: 32, brick: 0 };
    let (mut d, _) = format::encode_level(&sphere_df(32, [16.0; 3], 6.0), dense);
    d[100] = 192;
    let e = format::decode_level(&d, dense, 0).unwrap_err();
    assert!(e.to_string().contains("unused code 192"), "{e}");
}

#[test]
fn hashes_match_references_and_see_every_change() {
    // FNV-1a 64 reference values.
    assert_eq!(format::fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
    assert_eq!(format::fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
    assert_eq!(format::fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    let mut rng = Rng::new(9);
    let data: Vec<u8> = (0..1000).map(|_| rng.next_u64() as u8).collect();
    let base = format::checksum(&data);
    assert_eq!(
        base,
        format::Checksum::new(1000)
            .update(&data[..512])
            .update(&data[512..])
            .finish()
    );
    for i in (0..1000).step_by(37) {
        let mut d = data.clone();
        d[i] ^= 1 << (i % 8);
        assert_ne!(format::checksum(&d), base, "flip at {i}");
    }
    assert_ne!(format::checksum(&data[..999]), base);
    let mut longer = data.clone();
    longer.push(0);
    assert_ne!(format::checksum(&longer), base, "a zero byte appended");
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("x.onnx");
    std::fs::write(&p, &data).unwrap();
    assert_eq!(fingerprint_file(&p).unwrap(), format::fnv1a64(&data));
    assert!(fingerprint_file(dir.path().join("missing")).is_err());
}

// ---------------------------------------------------------------------------------
// Synthetic databases: round trip, k-NN, file checks

#[test]
fn database_is_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<Database>();
}

#[test]
fn synthetic_database_round_trips() {
    let (dir, recs) = syn_db();
    let db = Database::open(dir.path()).unwrap();
    assert_eq!(db.len(), 3);
    assert!(!db.is_empty());
    let info = db.info();
    assert_eq!(info.version, FORMAT_VERSION);
    assert_eq!(info.classifier_fingerprint, 0x0123_4567_89ab_cdef);
    assert_eq!(info.embedding_dim, SYN_DIM);
    assert_eq!(info.levels, LEVELS.to_vec());
    assert_eq!(
        info.file_len,
        std::fs::metadata(dir.path().join(DATA_FILE)).unwrap().len()
    );
    assert_eq!(db.file_len(), info.file_len);
    for (i, r) in recs.iter().enumerate() {
        assert_eq!(
            db.entry(i).unwrap(),
            &DbEntry {
                id: r.id.clone(),
                class: r.class.clone()
            }
        );
        assert_eq!(db.find(&r.id), Some(i));
        assert_eq!(db.embedding(i).unwrap(), r.embedding.as_slice());
        let p = db.pyramid(i).unwrap();
        for (l, dim) in LEVELS.into_iter().enumerate() {
            let want = &r.pyramid.levels()[l];
            let err = max_abs_diff(want, &p.levels()[l]);
            assert!(err <= 1.0 / 128.0 + 1e-6, "shape {i} level {dim}: {err}");
            assert_eq!(&db.level(i, dim).unwrap(), &p.levels()[l]);
            assert_eq!(&db.levels(i).unwrap()[l], &p.levels()[l]);
        }
    }
    assert!(db.entry(3).is_none());
    assert!(db.embedding(3).is_none());
    assert!(matches!(
        db.pyramid(3),
        Err(DatabaseError::ShapeIndex { index: 3, len: 3 })
    ));
    assert!(matches!(
        db.level(0, 48),
        Err(DatabaseError::Level { dim: 48 })
    ));
    db.check_classifier(0x0123_4567_89ab_cdef).unwrap();
    let e = db.check_classifier(1).unwrap_err();
    assert!(matches!(e, DatabaseError::ClassifierMismatch { .. }));
    assert!(e.to_string().contains("0000000000000001"), "{e}");
    // The manifest stores the fingerprint as hex.
    let text = std::fs::read_to_string(dir.path().join(MANIFEST_FILE)).unwrap();
    assert!(
        text.contains("\"classifier_fingerprint\": \"0123456789abcdef\""),
        "{text}"
    );
    // Most 128³ bricks are far from the sphere and take no space.
    let full = 3 * (32usize.pow(3) + 64usize.pow(3) + 128usize.pow(3));
    assert!(
        (info.file_len as usize) < full / 3,
        "{} bytes",
        info.file_len
    );
}

#[test]
fn nearest_finds_each_shape_and_matches_brute_force() {
    let (dir, recs) = syn_db();
    let db = Database::open(dir.path()).unwrap();
    for (i, r) in recs.iter().enumerate() {
        let hits = db.nearest(&r.embedding, 1).unwrap();
        assert_eq!(hits.len(), 1);
        assert_eq!(hits[0].index, i);
        assert!(hits[0].distance < 1e-3, "{}", hits[0].distance);
    }
    let mut rng = Rng::new(5);
    for _ in 0..20 {
        let q = random_unit(&mut rng, SYN_DIM);
        let hits = db.nearest(&q, 10).unwrap();
        assert_eq!(hits.len(), 3, "k is capped at the database size");
        let mut brute: Vec<(f32, usize)> = recs
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let d2: f32 = r
                    .embedding
                    .iter()
                    .zip(&q)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum();
                (d2.sqrt(), i)
            })
            .collect();
        brute.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (h, (d, i)) in hits.iter().zip(&brute) {
            assert_eq!(h.index, *i);
            assert!((h.distance - d).abs() < 1e-4, "{} vs {d}", h.distance);
        }
    }
    assert!(db.nearest(&recs[0].embedding, 0).unwrap().is_empty());
    let e = db.nearest(&[0.0; 15], 3).unwrap_err();
    assert!(
        matches!(
            e,
            DatabaseError::EmbeddingDim {
                expected: 16,
                got: 15
            }
        ),
        "{e}"
    );
    let e = db.nearest(&vec![0.5; 128], 3).unwrap_err();
    assert!(e.to_string().contains("128 values"), "{e}");
    let mut bad = recs[0].embedding.clone();
    bad[4] = f32::NAN;
    assert!(matches!(
        db.nearest(&bad, 1),
        Err(DatabaseError::NonFinite { index: 4 })
    ));
}

#[test]
fn nearest_is_exact_on_many_full_length_embeddings() {
    // 300 random 128-d embeddings: the k-d tree agrees with brute force.
    let dir = tempfile::tempdir().unwrap();
    let mut meta = syn_meta();
    meta.embedding_dim = 128;
    meta.classes = vec!["ball".into()];
    let mut w = DatabaseWriter::create(dir.path(), meta).unwrap();
    let mut rng = Rng::new(77);
    let p = Pyramid::new([
        Grid::cube(32, 3.0),
        Grid::cube(64, 3.0),
        Grid::cube(128, 3.0),
    ])
    .unwrap();
    let mut embs = Vec::new();
    for i in 0..300 {
        let e = random_unit(&mut rng, 128);
        w.push(&ShapeRecord {
            id: format!("s{i}"),
            class: "ball".into(),
            pyramid: p.clone(),
            embedding: e.clone(),
        })
        .unwrap();
        embs.push(e);
    }
    w.finish().unwrap();
    let db = Database::open(dir.path()).unwrap();
    for _ in 0..25 {
        let q = random_unit(&mut rng, 128);
        let hits = db.nearest(&q, 3).unwrap();
        let mut brute: Vec<(f32, usize)> = embs
            .iter()
            .enumerate()
            .map(|(i, e)| {
                (
                    e.iter()
                        .zip(&q)
                        .map(|(a, b)| (a - b).powi(2))
                        .sum::<f32>()
                        .sqrt(),
                    i,
                )
            })
            .collect();
        brute.sort_by(|a, b| a.0.total_cmp(&b.0));
        let got: Vec<usize> = hits.iter().map(|h| h.index).collect();
        let want: Vec<usize> = brute[..3].iter().map(|b| b.1).collect();
        assert_eq!(got, want);
    }
    // Empty pyramids (all truncated) store only bitmaps.
    assert_eq!(db.pyramid(299).unwrap(), p);
}

#[test]
fn writer_rejects_bad_shapes_and_leaves_no_temp_file() {
    let dir = tempfile::tempdir().unwrap();
    let recs = syn_records();
    let mut w = DatabaseWriter::create(dir.path(), syn_meta()).unwrap();
    let mut r = recs[0].clone();
    r.embedding.pop();
    assert!(w.push(&r).unwrap_err().to_string().contains("15 values"));
    let mut r = recs[0].clone();
    r.class = "cube".into();
    assert!(w.push(&r).unwrap_err().to_string().contains("cube"));
    let mut r = recs[0].clone();
    r.id.clear();
    assert!(w.push(&r).is_err());
    let mut r = recs[0].clone();
    r.embedding[0] = f32::INFINITY;
    assert!(w.push(&r).is_err());
    w.push(&recs[0]).unwrap();
    assert!(
        w.push(&recs[0])
            .unwrap_err()
            .to_string()
            .contains("already")
    );
    assert_eq!(w.len(), 1);
    drop(w);
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(left.is_empty(), "an unfinished writer left {left:?}");
    let mut meta = syn_meta();
    meta.embedding_dim = 129;
    assert!(DatabaseWriter::create(dir.path(), meta).is_err());
    // Rewriting a database replaces both files and leaves no temporaries.
    let mut w = DatabaseWriter::create(dir.path(), syn_meta()).unwrap();
    w.push(&recs[1]).unwrap();
    w.finish().unwrap();
    let mut w = DatabaseWriter::create(dir.path(), syn_meta()).unwrap();
    w.push(&recs[2]).unwrap();
    w.finish().unwrap();
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, [DATA_FILE, MANIFEST_FILE]);
    let db = Database::open(dir.path()).unwrap();
    assert_eq!(db.entry(0).unwrap().id, "bubble_a");
}

#[test]
fn wrong_magic_version_and_truncation_are_errors_naming_the_file() {
    let d = syn_copy();
    let good = read_bin(d.path());

    let mut b = good.clone();
    b[0] = b'X';
    write_bin(d.path(), &b);
    expect_open_error(d.path(), DATA_FILE, "magic");

    let mut b = good.clone();
    b[8..12].copy_from_slice(&2u32.to_le_bytes());
    write_bin(d.path(), &b);
    let e = expect_open_error(d.path(), DATA_FILE, "version 2");
    assert!(matches!(
        e,
        DatabaseError::Version {
            found: 2,
            expected: 1,
            ..
        }
    ));

    for len in [
        0,
        5,
        10,
        100,
        format::HEADER_LEN,
        good.len() / 2,
        good.len() - 1,
    ] {
        write_bin(d.path(), &good[..len]);
        let e = Database::open(d.path()).expect_err("truncated file opened");
        assert!(matches!(e, DatabaseError::Corrupt { .. }), "{len}: {e}");
        assert!(e.to_string().contains(DATA_FILE), "{e}");
    }
    write_bin(d.path(), &good[..good.len() - 1]);
    expect_open_error(d.path(), DATA_FILE, "truncated");
    let mut b = good.clone();
    b.extend_from_slice(&[0; 16]);
    write_bin(d.path(), &b);
    expect_open_error(d.path(), DATA_FILE, "extended");

    // The manifest's version is checked too.
    write_bin(d.path(), &good);
    let mpath = d.path().join(MANIFEST_FILE);
    let text = std::fs::read_to_string(&mpath).unwrap();
    std::fs::write(&mpath, text.replace("\"version\": 1", "\"version\": 9")).unwrap();
    expect_open_error(d.path(), MANIFEST_FILE, "version 9");
    std::fs::write(&mpath, &text).unwrap();
    Database::open(d.path()).unwrap();
}

#[test]
fn damaged_metadata_and_bad_offsets_are_errors() {
    let d = syn_copy();
    let good = read_bin(d.path());
    let manifest = std::fs::read_to_string(d.path().join(MANIFEST_FILE)).unwrap();
    let restore = || {
        write_bin(d.path(), &good);
        std::fs::write(d.path().join(MANIFEST_FILE), &manifest).unwrap();
    };
    let idx = u64_at(&good, 112) as usize;

    // A changed index byte without a matching checksum: the checksum catches it.
    let mut b = good.clone();
    b[idx + 3] ^= 0x10;
    write_bin(d.path(), &b);
    expect_open_error(d.path(), DATA_FILE, "checksum");

    // Damage behind a recomputed checksum (then the good files back).
    let resealed = |edit: &dyn Fn(&mut Vec<u8>), what: &str| {
        let mut b = good.clone();
        edit(&mut b);
        reseal(d.path(), &mut b);
        write_bin(d.path(), &b);
        expect_open_error(d.path(), DATA_FILE, what);
        restore();
    };

    // The same damage behind a recomputed checksum: the offset check catches it.
    resealed(&|b| b[idx + 24 + 1] ^= 0x01, "bad offset"); // shape 0, level 1: offset
    // An offset far past the end of the file.
    let last = idx + (3 * 3 - 1) * 24;
    let far = (good.len() as u64 * 4).to_le_bytes();
    resealed(&|b| b[last..last + 8].copy_from_slice(&far), "bad offset");
    // A blob length that does not match its brick count.
    resealed(&|b| b[idx + 2 * 24 + 12] ^= 0x01, "expected"); // shape 0, level 2: bricks
    // A section offset in the header.
    resealed(&|b| b[88] ^= 0x04, "names section"); // names offset
    // A non-UTF-8 name.
    let names_at = u64_at(&good, 88) as usize;
    resealed(&|b| b[names_at + 2] = 0xff, "UTF-8");
    // A non-finite embedding.
    let emb_at = u64_at(&good, 104) as usize;
    let nan = f32::NAN.to_le_bytes();
    resealed(
        &|b| b[emb_at..emb_at + 4].copy_from_slice(&nan),
        "non-finite",
    );
    Database::open(d.path()).unwrap();
}

#[test]
fn damaged_level_data_fails_when_decoded() {
    let d = syn_copy();
    let good = read_bin(d.path());
    let idx = u64_at(&good, 112) as usize;
    // Shape 1, level 2 (128³): its first stored brick byte.
    let rec = idx + (3 + 2) * 24;
    let off = u64_at(&good, rec) as usize;
    let mut b = good.clone();
    let bitmap = LevelLayout {
        dim: 128,
        brick: format::WRITER_BRICKS[2] as usize,
    }
    .bitmap_len();
    b[off + bitmap + 10] ^= 0x01;
    write_bin(d.path(), &b);
    let db = Database::open(d.path()).expect("metadata is intact");
    db.pyramid(0).unwrap();
    db.level(1, 64).unwrap();
    let e = db.level(1, 128).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains(&d.path().join(DATA_FILE).display().to_string()),
        "{msg}"
    );
    assert!(msg.contains("ball_b") && msg.contains("checksum"), "{msg}");
    assert!(db.pyramid(1).is_err());
    drop(db);

    // An unused code behind a matching blob checksum.
    let mut b = good.clone();
    let len = u32::from_le_bytes(b[rec + 8..rec + 12].try_into().unwrap()) as usize;
    b[off + len - 1] = 230;
    let sum = format::checksum(&b[off..off + len]);
    b[rec + 16..rec + 24].copy_from_slice(&sum.to_le_bytes());
    reseal(d.path(), &mut b);
    write_bin(d.path(), &b);
    let db = Database::open(d.path()).unwrap();
    let e = db.pyramid(1).unwrap_err();
    assert!(e.to_string().contains("unused code 230"), "{e}");
}

#[test]
fn every_single_byte_change_of_the_metadata_is_handled() {
    // A small database (two small spheres, 4-d embeddings). Flip each byte of the
    // header, names, embeddings and index, with and without a recomputed checksum:
    // opening must return (never panic); without the recomputed checksum every change
    // is refused, and with it only changed embedding values, the checksum field (which
    // the recomputation restores) or a blob checksum (then that level fails to decode)
    // pass the structural checks.
    let d = tempfile::tempdir().unwrap();
    let mut meta = syn_meta();
    meta.embedding_dim = 4;
    let mut w = DatabaseWriter::create(d.path(), meta).unwrap();
    for (i, (id, class)) in [("ball_a", "ball"), ("bubble_a", "bubble")]
        .into_iter()
        .enumerate()
    {
        w.push(&ShapeRecord {
            id: id.into(),
            class: class.into(),
            pyramid: sphere_pyramid([10.0 + 8.0 * i as f32, 16.0, 16.0], 1.5),
            embedding: vec![0.5, -0.5, 0.5, i as f32 - 0.5],
        })
        .unwrap();
    }
    w.finish().unwrap();
    let good = read_bin(d.path());
    let manifest = std::fs::read_to_string(d.path().join(MANIFEST_FILE)).unwrap();
    let names_at = u64_at(&good, 88) as usize;
    let idx = u64_at(&good, 112) as usize;
    let emb = u64_at(&good, 104) as usize..idx;
    let positions: Vec<usize> = (0..format::HEADER_LEN)
        .chain(names_at..good.len())
        .collect();
    for &p in &positions {
        for resealed in [false, true] {
            let mut b = good.clone();
            b[p] ^= 0x5a;
            std::fs::write(d.path().join(MANIFEST_FILE), &manifest).unwrap();
            if resealed {
                reseal(d.path(), &mut b);
            }
            write_bin(d.path(), &b);
            match Database::open(d.path()) {
                Err(e) => {
                    let m = e.to_string();
                    assert!(
                        m.contains(DATA_FILE) || m.contains(MANIFEST_FILE),
                        "{p}: {m}"
                    );
                }
                Ok(db) => {
                    assert!(resealed, "byte {p} changed and the file still opened");
                    // A blob checksum in the index: the file opens, that level fails.
                    let blob_sum = (p >= idx && (p - idx) % 24 >= 16).then(|| (p - idx) / 72);
                    assert!(
                        emb.contains(&p) || (128..136).contains(&p) || blob_sum.is_some(),
                        "byte {p} changed behind a valid checksum and the file opened"
                    );
                    for i in 0..db.len() {
                        let r = db.pyramid(i);
                        if blob_sum == Some(i) {
                            let e = r.unwrap_err().to_string();
                            assert!(e.contains("checksum mismatch"), "{p}: {e}");
                        } else {
                            r.unwrap();
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn manifest_problems_are_errors_naming_the_manifest() {
    let d = syn_copy();
    let mpath = d.path().join(MANIFEST_FILE);
    let text = std::fs::read_to_string(&mpath).unwrap();

    std::fs::write(&mpath, "{ not json").unwrap();
    expect_open_error(d.path(), MANIFEST_FILE, "not a valid database manifest");

    std::fs::write(&mpath, text.replace("\"ball_b\"", "\"ball_z\"")).unwrap();
    expect_open_error(d.path(), MANIFEST_FILE, "ball_z");

    let mut info: DbInfo = serde_json::from_str(&text).unwrap();
    info.classifier_fingerprint ^= 1;
    std::fs::write(&mpath, serde_json::to_string(&info).unwrap()).unwrap();
    expect_open_error(d.path(), MANIFEST_FILE, "fingerprint");

    let mut info: DbInfo = serde_json::from_str(&text).unwrap();
    info.meta_checksum ^= 1;
    std::fs::write(&mpath, serde_json::to_string(&info).unwrap()).unwrap();
    expect_open_error(d.path(), MANIFEST_FILE, "different builds");

    std::fs::remove_file(&mpath).unwrap();
    expect_open_error(d.path(), MANIFEST_FILE, "");
    std::fs::write(&mpath, &text).unwrap();
    std::fs::remove_file(d.path().join(DATA_FILE)).unwrap();
    let e = expect_open_error(d.path(), DATA_FILE, "");
    assert!(matches!(e, DatabaseError::Io { .. }));
}

// ---------------------------------------------------------------------------------
// Builds with the committed classifier

fn classifier_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models/classifier.onnx")
}

fn classifier() -> &'static ClassifierModel {
    static C: OnceLock<ClassifierModel> = OnceLock::new();
    C.get_or_init(|| ClassifierModel::load(classifier_path()).expect("committed classifier"))
}

fn small_spec(out: &Path) -> BuildSpec {
    BuildSpec {
        out: out.to_path_buf(),
        per_class: 1,
        seed: 3,
        mesh_library: None,
        classes: Some(vec!["lamp".into(), "chair".into()]),
        exclude: Vec::new(),
        with_procedural: false,
    }
}

/// A two-shape procedural database built once per test process (default thread pool).
fn built() -> &'static tempfile::TempDir {
    static B: OnceLock<tempfile::TempDir> = OnceLock::new();
    B.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let fp = fingerprint_file(classifier_path()).unwrap();
        build(&small_spec(dir.path()), classifier(), fp, &|| {}).unwrap();
        dir
    })
}

#[test]
fn build_stores_exact_pyramids_ids_and_embeddings() {
    let dir = built();
    let db = Database::open(dir.path()).unwrap();
    let info = db.info();
    assert_eq!(
        info.classes,
        ["chair", "lamp"],
        "classes in generator order"
    );
    assert_eq!(info.source, DbSource::Procedural);
    assert_eq!((info.seed, info.per_class), (3, 1));
    assert_eq!(
        info.classifier_fingerprint,
        fingerprint_file(classifier_path()).unwrap()
    );
    assert_eq!(info.embedding_dim, classifier().embedding_dim());
    assert!(info.skipped.is_empty());
    assert_eq!(db.len(), 2);
    for (i, (class, cid)) in [("chair", 0usize), ("lamp", 3)].into_iter().enumerate() {
        let seed = procedural_seed(3, cid, 0);
        let e = db.entry(i).unwrap();
        assert_eq!(e.class, class);
        assert_eq!(e.id, format!("{class}_{seed:010}"));
        let mesh = crate::shapes::generate(class, seed).unwrap();
        let exact = crate::geometry::exact_df_levels(&mesh, &LEVELS).unwrap();
        let p = db.pyramid(i).unwrap();
        for (l, g) in exact.iter().enumerate() {
            let err = max_abs_diff(g, &p.levels()[l]);
            assert!(
                err <= 1.0 / 128.0 + 1e-6,
                "{class} level {}: {err}",
                LEVELS[l]
            );
        }
        let (_, emb) = classifier().classify(&exact[0], true).unwrap();
        assert_eq!(db.embedding(i).unwrap(), emb.as_slice());
        let norm: f32 = emb.iter().map(|v| v * v).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-3, "embedding norm {norm}");
        let hits = db.nearest(&emb, 2).unwrap();
        assert_eq!(hits[0].index, i);
        assert!(hits[0].distance < 1e-4);
        assert!(hits[1].distance > hits[0].distance);
    }
    let e = db.nearest(&[0.0; 3], 1).unwrap_err();
    assert!(
        matches!(e, DatabaseError::EmbeddingDim { got: 3, .. }),
        "{e}"
    );
}

#[test]
fn builds_are_deterministic_across_thread_counts() {
    let a = built();
    let b = tempfile::tempdir().unwrap();
    let fp = fingerprint_file(classifier_path()).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let ticks = std::sync::atomic::AtomicUsize::new(0);
    pool.install(|| {
        build(&small_spec(b.path()), classifier(), fp, &|| {
            ticks.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        })
    })
    .unwrap();
    assert_eq!(ticks.into_inner(), 2);
    for f in [DATA_FILE, MANIFEST_FILE] {
        let (x, y) = (
            std::fs::read(a.path().join(f)).unwrap(),
            std::fs::read(b.path().join(f)).unwrap(),
        );
        assert!(x == y, "{f} differs between a 1-thread and a default build");
    }
}

/// A mesh library of the procedural shapes `models` (`<class>/m<seed>.obj`) and one
/// mesh that cannot be measured, `table/broken.obj`.
fn library_with_a_broken_mesh(models: &[(&str, u64)]) -> tempfile::TempDir {
    let lib = tempfile::tempdir().unwrap();
    for &(class, seed) in models {
        let dir = lib.path().join(class);
        std::fs::create_dir_all(&dir).unwrap();
        let m = crate::shapes::generate(class, seed).unwrap();
        crate::mesh::io::write_obj(dir.join(format!("m{seed}.obj")), &m).unwrap();
    }
    std::fs::write(lib.path().join("table/broken.obj"), "v 0 0 0\nf 1 2 3\n").unwrap();
    lib
}

#[test]
fn build_from_a_mesh_library_skips_broken_meshes() {
    let lib = library_with_a_broken_mesh(&[("chair", 11), ("table", 12)]);
    let out = tempfile::tempdir().unwrap();
    let spec = BuildSpec {
        out: out.path().to_path_buf(),
        per_class: 4,
        seed: 1,
        mesh_library: Some(lib.path().to_path_buf()),
        classes: None,
        exclude: Vec::new(),
        with_procedural: false,
    };
    assert_eq!(planned_shapes(&spec).unwrap(), 3);
    let report = build(&spec, classifier(), 99, &|| {}).unwrap();
    assert_eq!(report.info.shapes.len(), 2);
    assert_eq!(report.info.skipped.len(), 1, "{:?}", report.info.skipped);
    assert!(
        report.info.skipped[0].contains("broken"),
        "{:?}",
        report.info.skipped
    );
    assert_eq!(
        report.info.source,
        DbSource::MeshLibrary {
            path: lib.path().display().to_string()
        }
    );
    let db = Database::open(out.path()).unwrap();
    assert_eq!(
        db.entry(0).unwrap(),
        &DbEntry {
            id: "m11".into(),
            class: "chair".into()
        }
    );
    assert_eq!(
        db.entry(1).unwrap(),
        &DbEntry {
            id: "m12".into(),
            class: "table".into()
        }
    );
    assert_eq!(db.info().classifier_fingerprint, 99);
    let mut chair = crate::shapes::generate("chair", 11).unwrap();
    chair.normalize_to_object_frame().unwrap();
    let want = crate::geometry::exact_df(&chair, 32).unwrap();
    assert!(max_abs_diff(&want, &db.level(0, 32).unwrap()) <= 1.0 / 128.0 + 1e-4);

    // Leaving out a model (as `build-db --exclude-test-of` does for a dataset's test
    // split): the other class is unaffected, names of other classes do not match.
    let out2 = tempfile::tempdir().unwrap();
    let without = BuildSpec {
        out: out2.path().to_path_buf(),
        exclude: vec![
            ("chair".into(), "m11".into()),
            ("chair".into(), "m12".into()),
        ],
        ..spec.clone()
    };
    assert_eq!(planned_shapes(&without).unwrap(), 2);
    let report = build(&without, classifier(), 99, &|| {}).unwrap();
    assert_eq!(report.excluded, 1);
    let db = Database::open(out2.path()).unwrap();
    assert_eq!(db.len(), 1);
    assert_eq!(db.entry(0).unwrap().id, "m12");

    let bad = BuildSpec {
        classes: Some(vec!["boat".into()]),
        ..spec.clone()
    };
    assert!(
        build(&bad, classifier(), 99, &|| {})
            .unwrap_err()
            .to_string()
            .contains("boat")
    );
}

#[test]
fn a_mixed_build_adds_the_library_database_part_to_procedural_shapes() {
    use crate::sources::split::{LibraryPart, SplitFile, part_of};
    // A library with a fixed split: two chair models of its database part, one of its
    // validation part (which must never go into a database).
    let lib = tempfile::tempdir().unwrap();
    let pick = |part: LibraryPart, n: usize| -> Vec<String> {
        (0..200)
            .map(|i| format!("m{i}"))
            .filter(|m| part_of(m) == part)
            .take(n)
            .collect()
    };
    let (db_models, val_models) = (
        pick(LibraryPart::Database, 2),
        pick(LibraryPart::Validation, 1),
    );
    let dir = lib.path().join("chair");
    std::fs::create_dir_all(&dir).unwrap();
    for (i, m) in db_models.iter().chain(&val_models).enumerate() {
        let mesh = crate::shapes::generate("chair", 40 + i as u64).unwrap();
        crate::mesh::io::write_obj(dir.join(format!("{m}.obj")), &mesh).unwrap();
    }
    SplitFile::new(
        db_models
            .iter()
            .chain(&val_models)
            .map(|m| ("chair".to_string(), m.clone(), None)),
    )
    .save(lib.path())
    .unwrap();
    let out = tempfile::tempdir().unwrap();
    let spec = BuildSpec {
        out: out.path().to_path_buf(),
        per_class: 1,
        seed: 1,
        mesh_library: Some(lib.path().to_path_buf()),
        classes: Some(vec!["table".into(), "chair".into()]),
        exclude: Vec::new(),
        with_procedural: true,
    };
    // 1 procedural shape per class (chair, table) + 1 library chair (per_class caps the
    // library too), never the validation model.
    assert_eq!(planned_shapes(&spec).unwrap(), 3);
    let report = build(&spec, classifier(), 99, &|| {}).unwrap();
    let info = &report.info;
    assert_eq!(info.classes, ["chair", "table"]);
    assert_eq!(
        info.source,
        DbSource::ProceduralAndLibrary {
            path: lib.path().display().to_string()
        }
    );
    let db = Database::open(out.path()).unwrap();
    let ids: Vec<String> = (0..db.len())
        .map(|i| db.entry(i).unwrap().id.clone())
        .collect();
    assert!(
        ids[0].starts_with("chair_") && ids[1].starts_with("table_"),
        "{ids:?}"
    );
    assert!(db_models.contains(&ids[2]), "{ids:?}");
    assert!(!ids.contains(&val_models[0]));
    // per_class caps each class of both sources; --classes restricts both.
    let more = BuildSpec {
        per_class: 5,
        ..spec.clone()
    };
    assert_eq!(planned_shapes(&more).unwrap(), 5 + 5 + 2);
    let tables = BuildSpec {
        classes: Some(vec!["table".into()]),
        ..spec.clone()
    };
    assert_eq!(planned_shapes(&tables).unwrap(), 1);
    // A library class the generator does not have is refused in a mixed build.
    let lib2 = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(lib2.path().join("bench")).unwrap();
    let mesh = crate::shapes::generate("table", 5).unwrap();
    crate::mesh::io::write_obj(lib2.path().join("bench/b1.obj"), &mesh).unwrap();
    let bad = BuildSpec {
        mesh_library: Some(lib2.path().to_path_buf()),
        classes: None,
        ..spec.clone()
    };
    let e = planned_shapes(&bad).unwrap_err().to_string();
    assert!(e.contains("\"bench\""), "{e}");
}

#[test]
fn specs_are_validated_and_seeds_never_collide() {
    let out = Path::new("/nonexistent/never-created");
    let mut spec = small_spec(out);
    spec.per_class = 0;
    assert!(matches!(
        planned_shapes(&spec),
        Err(DatabaseError::Invalid(_))
    ));
    spec.per_class = CLASS_SEED_STRIDE as usize + 1;
    assert!(planned_shapes(&spec).is_err());
    spec.per_class = 2;
    spec.classes = Some(vec!["dragon".into()]);
    assert!(
        planned_shapes(&spec)
            .unwrap_err()
            .to_string()
            .contains("dragon")
    );
    spec.classes = Some(vec![]);
    assert!(planned_shapes(&spec).is_err());
    spec.classes = None;
    assert_eq!(planned_shapes(&spec).unwrap(), 16);
    assert_eq!(planned_shapes(&BuildSpec::default_in(out)).unwrap(), 256);

    let mut seen = std::collections::HashSet::new();
    for base in [0u64, 1, 2] {
        for c in 0..CLASSES.len() {
            for i in [0usize, 1, 31, CLASS_SEED_STRIDE as usize - 1] {
                assert!(seen.insert(procedural_seed(base, c, i)), "{base} {c} {i}");
            }
        }
        for range in [
            crate::datagen::SeedRange::Train,
            crate::datagen::SeedRange::Test,
        ] {
            for i in [0u64, 1, 1000, crate::datagen::RANGE_SPAN - 1] {
                let s = crate::datagen::model_seed(base, range, i);
                assert!(!seen.contains(&s), "train/test seed {s} is a database seed");
            }
        }
    }
}

#[test]
fn ensure_default_leaves_an_existing_database_alone() {
    let d = syn_copy();
    let before = read_bin(d.path());
    assert!(!ensure_default(d.path(), "/nonexistent/classifier.onnx", None, &|| {}).unwrap());
    assert_eq!(read_bin(d.path()), before);
    // With no database it needs the classifier; a missing one is an error naming it.
    let empty = tempfile::tempdir().unwrap();
    let e = ensure_default(empty.path(), "/nonexistent/classifier.onnx", None, &|| {}).unwrap_err();
    assert!(
        e.to_string().contains("/nonexistent/classifier.onnx"),
        "{e}"
    );
    assert!(!empty.path().join(MANIFEST_FILE).exists());
}

#[test]
fn identical_embeddings_and_empty_databases_work() {
    // 100 shapes with one embedding (more than a k-d tree bucket): ties by index.
    let dir = tempfile::tempdir().unwrap();
    let mut meta = syn_meta();
    meta.embedding_dim = 8;
    let p = Pyramid::new([
        Grid::cube(32, 3.0),
        Grid::cube(64, 3.0),
        Grid::cube(128, 3.0),
    ])
    .unwrap();
    let mut w = DatabaseWriter::create(dir.path(), meta.clone()).unwrap();
    for i in 0..100 {
        w.push(&ShapeRecord {
            id: format!("same{i}"),
            class: "ball".into(),
            pyramid: p.clone(),
            embedding: vec![0.25; 8],
        })
        .unwrap();
    }
    w.finish().unwrap();
    let db = Database::open(dir.path()).unwrap();
    let hits = db.nearest(&[0.25; 8], 5).unwrap();
    assert_eq!(hits.len(), 5);
    assert!(hits.iter().all(|h| h.distance == 0.0));
    assert!(hits.windows(2).all(|w| w[0].index < w[1].index), "{hits:?}");
    let far = db.nearest(&[1.0; 8], 100).unwrap();
    assert_eq!(far.len(), 100);
    assert!((far[0].distance - (8.0f32 * 0.75 * 0.75).sqrt()).abs() < 1e-5);

    // A writer finished without shapes gives a valid, empty database.
    let empty = tempfile::tempdir().unwrap();
    DatabaseWriter::create(empty.path(), meta)
        .unwrap()
        .finish()
        .unwrap();
    let db = Database::open(empty.path()).unwrap();
    assert!(db.is_empty());
    assert!(db.nearest(&[0.0; 8], 3).unwrap().is_empty());
    assert!(matches!(
        db.pyramid(0),
        Err(DatabaseError::ShapeIndex { .. })
    ));
}

#[test]
fn stale_temp_files_of_a_killed_build_are_removed_and_live_ones_kept() {
    let dir = tempfile::tempdir().unwrap();
    // Files of this naming scheme that no process holds (a writer killed before its
    // rename): whatever the pid says, ours included (a restarted container's server
    // has its predecessor's pid).
    let dead = [
        dir.path().join(format!(".{DATA_FILE}.4294967000.0.tmp")),
        dir.path()
            .join(format!(".{MANIFEST_FILE}.4294967000.1.tmp")),
        dir.path()
            .join(format!(".{SHARD_FILE}.{}.999.tmp", std::process::id())),
    ];
    // A live build's temporary: the writer holds it.
    let live = DatabaseWriter::create(dir.path(), syn_meta()).unwrap();
    let live_tmp: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(live_tmp.len(), 1, "{live_tmp:?}");
    // Names that only look alike are never touched.
    let other = [
        dir.path().join(DATA_FILE),
        dir.path().join(".database.bin.tmp"),
        dir.path().join(".notes.4294967000.0.tmp"),
        dir.path().join(format!(".{DATA_FILE}.4294967000.x.tmp")),
    ];
    for p in dead.iter().chain(other.iter()) {
        std::fs::write(p, b"partial").unwrap();
    }
    assert_eq!(remove_stale_temp_files(dir.path()), 3);
    assert!(dead.iter().all(|p| !p.exists()));
    assert!(live_tmp[0].exists());
    assert!(other.iter().all(|p| p.exists()));
    // A new writer clears them too, and keeps the live one.
    for p in &dead {
        std::fs::write(p, b"partial").unwrap();
    }
    let second = DatabaseWriter::create(dir.path(), syn_meta()).unwrap();
    assert!(dead.iter().all(|p| !p.exists()));
    assert!(live_tmp[0].exists());
    drop((live, second));
    assert!(!live_tmp[0].exists());
    // A missing folder removes nothing and does not fail.
    assert_eq!(remove_stale_temp_files(&dir.path().join("missing")), 0);
}

#[test]
fn library_shards_merge_into_the_single_build_with_its_skipped_list() {
    let lib = library_with_a_broken_mesh(&[("chair", 11), ("chair", 13), ("table", 12)]);
    let root = tempfile::tempdir().unwrap();
    let spec = |out: &str| BuildSpec {
        out: root.path().join(out),
        per_class: 4,
        seed: 1,
        mesh_library: Some(lib.path().to_path_buf()),
        classes: None,
        exclude: Vec::new(),
        with_procedural: false,
    };
    let single = build(&spec("single"), classifier(), 99, &|| {}).unwrap();
    assert_eq!(single.info.skipped.len(), 1);
    let mut dirs = Vec::new();
    for i in [1, 0] {
        let s = crate::shard::Shard::new(i, 2).unwrap();
        let r = build_shard(&spec(&format!("s{i}")), s, classifier(), 99, &|| {}).unwrap();
        assert_eq!(r.shard.shard, s);
        assert_eq!(r.shard.planned, 4);
        assert_eq!(r.shard.jobs.len() + r.shard.failed.len(), 2);
        // A shard is a valid database of its slice.
        assert_eq!(
            Database::open(root.path().join(format!("s{i}")))
                .unwrap()
                .len(),
            r.shard.jobs.len()
        );
        dirs.push(root.path().join(format!("s{i}")));
    }
    let merged = root.path().join("merged");
    let r = merge_shards(&merged, &dirs).unwrap();
    assert_eq!(r.shards, 2);
    assert_eq!(r.info, single.info);
    for f in [DATA_FILE, MANIFEST_FILE] {
        let (a, b) = (
            std::fs::read(root.path().join("single").join(f)).unwrap(),
            std::fs::read(merged.join(f)).unwrap(),
        );
        assert!(a == b, "{f} differs");
    }
    // A shard rebuilt differently after its record was written, and a record edited to
    // claim another shard's work, are refused.
    let rec_path = dirs[0].join(SHARD_FILE);
    let text = std::fs::read_to_string(&rec_path).unwrap();
    let mut rec: DbShardInfo = serde_json::from_str(&text).unwrap();
    rec.meta_checksum = "0000000000000000".into();
    std::fs::write(&rec_path, serde_json::to_string(&rec).unwrap()).unwrap();
    let e = merge_shards(&root.path().join("m1"), &dirs).unwrap_err();
    assert!(e.to_string().contains("rebuilt or changed"), "{e}");
    let mut rec: DbShardInfo = serde_json::from_str(&text).unwrap();
    rec.jobs[0] += 1; // a job of the other shard
    std::fs::write(&rec_path, serde_json::to_string(&rec).unwrap()).unwrap();
    let e = merge_shards(&root.path().join("m2"), &dirs).unwrap_err();
    assert!(e.to_string().contains("record lists others"), "{e}");
    std::fs::write(&rec_path, "{").unwrap();
    let e = merge_shards(&root.path().join("m3"), &dirs).unwrap_err();
    assert!(
        e.to_string().contains("not a valid database shard record"),
        "{e}"
    );
    assert!(!root.path().join("m1").join(MANIFEST_FILE).exists());
}
