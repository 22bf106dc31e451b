//! Tests of the HTTP wire format: options from the query and JSON, the JSON errors
//! naming their field, the floor policy, and the library types read and written as
//! they are.

use super::*;
use crate::server::error::ErrorKind;

fn q(pairs: &[(&str, &str)]) -> Vec<(String, String)> {
    pairs
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect()
}

#[test]
fn query_options() {
    let o = OptionsJson::from_query(&q(&[
        ("format", "glb"),
        ("resolution", "64"),
        ("include_coarse", ""),
        ("include_input", "false"),
        ("k", "5"),
    ]))
    .unwrap();
    let (c, f) = o.resolve("").unwrap();
    assert_eq!(f, MeshFormat::Glb);
    assert_eq!((c.resolution, c.k), (64, 5));
    assert!(c.include_coarse && !c.include_input && !c.include_neighbours);
    let (d, f) = OptionsJson::default().resolve("").unwrap();
    assert_eq!((d.resolution, d.k, f), (128, 3, MeshFormat::Ply));

    let e = OptionsJson::from_query(&q(&[("resolution", "big")])).unwrap_err();
    assert!(
        e.message.starts_with("resolution: must be a non-negative"),
        "{e}"
    );
    let e = OptionsJson::from_query(&q(&[("include_coarse", "maybe")])).unwrap_err();
    assert!(e.message.starts_with("include_coarse:"), "{e}");
    let e = OptionsJson::from_query(&q(&[("colour", "red")])).unwrap_err();
    assert!(
        e.message.contains("unknown query parameter \"colour\""),
        "{e}"
    );
    let o = OptionsJson::from_query(&q(&[("resolution", "48")])).unwrap();
    let e = o.resolve("").unwrap_err();
    assert_eq!(e.kind, ErrorKind::Invalid);
    assert!(e.message.starts_with("resolution:"), "{e}");
    let o = OptionsJson {
        k: Some(11),
        ..Default::default()
    };
    assert!(
        o.resolve("options")
            .unwrap_err()
            .message
            .starts_with("options.k:")
    );
    let o = OptionsJson::from_query(&q(&[
        ("max_triangles", "5000"),
        ("max_simplify_error", "0.02"),
    ]))
    .unwrap();
    let (c, _) = o.resolve("").unwrap();
    assert_eq!(
        (c.max_triangles, c.max_simplify_error),
        (Some(5000), Some(0.02))
    );
    for (pairs, start) in [
        (
            vec![("max_triangles", "11")],
            "max_triangles: must be between 12",
        ),
        (
            vec![("max_triangles", "2000001")],
            "max_triangles: must be between",
        ),
        (
            vec![("max_triangles", "500"), ("max_simplify_error", "2")],
            "max_simplify_error: must be a number in (0, 1]",
        ),
        (
            vec![("max_simplify_error", "0.1")],
            "max_simplify_error: only applies",
        ),
    ] {
        let e = OptionsJson::from_query(&q(&pairs))
            .unwrap()
            .resolve("")
            .unwrap_err();
        assert_eq!(e.kind, ErrorKind::Invalid);
        assert!(e.message.starts_with(start), "{e}");
    }
    let e = OptionsJson::from_query(&q(&[("max_triangles", "lots")])).unwrap_err();
    assert!(
        e.message
            .starts_with("max_triangles: must be a non-negative"),
        "{e}"
    );
    let e = OptionsJson::from_query(&q(&[("max_simplify_error", "x")])).unwrap_err();
    assert!(
        e.message
            .starts_with("max_simplify_error: must be a number"),
        "{e}"
    );
    let o = OptionsJson {
        max_triangles: Some(3),
        ..Default::default()
    };
    assert!(
        o.resolve("options")
            .unwrap_err()
            .message
            .starts_with("options.max_triangles:")
    );
    let o = OptionsJson {
        format: Some("stl".into()),
        ..Default::default()
    };
    assert!(
        o.resolve("options")
            .unwrap_err()
            .message
            .starts_with("options.format:")
    );
}

#[test]
fn json_errors_name_the_field() {
    let e = job_from_json(b"{\"tsdf\": ", 4).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Malformed);
    assert!(e.message.starts_with("body: not valid JSON"), "{e}");
    let e = job_from_json(b"{\"options\": {}} trailing", 4).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Malformed, "{e}");
    let e = job_from_json(br#"{"options": {"resolution": "x"}}"#, 4).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Invalid);
    assert!(e.message.starts_with("options.resolution:"), "{e}");
    let e = job_from_json(
        br#"{"tsdf": {"dims": [32,32,32], "data_base64": "", "colour": 1}}"#,
        4,
    )
    .unwrap_err();
    assert!(e.message.contains("colour"), "{e}");
    let e = job_from_json(b"{}", 4).unwrap_err();
    assert!(e.message.starts_with("body: give a tsdf or frames"), "{e}");
    let e =
        job_from_json(br#"{"tsdf": {"dims": [32,32,32], "data_base64": "!!"}}"#, 4).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Malformed);
    assert!(e.message.starts_with("tsdf.data_base64:"), "{e}");
    let frame = r#"{"depth_u16_base64": "AAAA", "pose": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]}"#;
    let body = format!(
        r#"{{"frames": {{"intrinsics": {{"width": 2, "height": 1, "fx": 1, "fy": 1, "cx": 0.5, "cy": 0}},
            "frames": [{frame}, {frame}]}}}}"#
    );
    let job = job_from_json(body.as_bytes(), 4).unwrap();
    match job.input {
        ScanInput::Frames { frames, spec, .. } => {
            assert_eq!(frames.len(), 2);
            assert_eq!(frames[1].path, "frames.frames[1]");
            assert_eq!(spec.depth_scale, 1000.0);
        }
        other => panic!("{other:?}"),
    }
    let e = job_from_json(body.as_bytes(), 1).unwrap_err();
    assert!(e.message.starts_with("frames.frames: 2 frames"), "{e}");
    let e = job_from_json(body.replace("\"fx\": 1", "\"fx\": 0").as_bytes(), 4).unwrap_err();
    assert!(e.message.starts_with("frames.intrinsics.fx:"), "{e}");
    let e = job_from_json(body.replace("\"width\": 2", "\"width\": -2").as_bytes(), 4).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Invalid);
    assert!(e.message.starts_with("frames.intrinsics.width:"), "{e}");
    let both = body.replace("\"pose\"", "\"depth_png_base64\": \"AAAA\", \"pose\"");
    let e = job_from_json(both.as_bytes(), 4).unwrap_err();
    assert!(
        e.message.starts_with("frames.frames[0]: give exactly one"),
        "{e}"
    );
}

#[test]
fn library_types_keep_their_wire_shape() {
    // Intrinsics are read as they are, unknown fields still refused.
    let frame = r#"{"depth_u16_base64": "AAAA", "pose": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]}"#;
    let body = |extra: &str| {
        format!(
            r#"{{"frames": {{"intrinsics": {{"width": 2, "height": 1, "fx": 1, "fy": 1, "cx": 0.5, "cy": 0{extra}}},
            "frames": [{frame}]}}}}"#
        )
    };
    match job_from_json(body("").as_bytes(), 4).unwrap().input {
        ScanInput::Frames { spec, .. } => assert_eq!(
            spec.intrinsics,
            Intrinsics {
                width: 2,
                height: 1,
                fx: 1.0,
                fy: 1.0,
                cx: 0.5,
                cy: 0.0
            }
        ),
        other => panic!("{other:?}"),
    }
    let e = job_from_json(body(r#", "k1": 0.1"#).as_bytes(), 4).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Invalid);
    assert!(e.message.starts_with("frames.intrinsics.k1:"), "{e}");
    assert!(e.message.contains("unknown field `k1`"), "{e}");
    let e = job_from_json(br#"{"frames": {"intrinsics": 5, "frames": []}}"#, 4).unwrap_err();
    assert!(e.message.contains("expected struct IntrinsicsJson"), "{e}");

    // The simplification is written without `attribute_aware`, in this order.
    #[derive(Serialize)]
    struct Answer {
        #[serde(serialize_with = "simplification_json")]
        simplification: Option<SimplifyReport>,
    }
    let r = SimplifyReport {
        max_triangles: 500,
        max_error: 0.01,
        triangles_before: 2000,
        triangles_after: 498,
        vertices_before: 1002,
        vertices_after: 251,
        error: 0.5,
        error_absolute: 0.25,
        reached: true,
        attribute_aware: true,
        sloppy: false,
    };
    let json = |simplification| serde_json::to_string(&Answer { simplification }).unwrap();
    assert_eq!(
        json(Some(r)),
        r#"{"simplification":{"max_triangles":500,"max_error":0.01,"triangles_before":2000,"triangles_after":498,"vertices_before":1002,"vertices_after":251,"error":0.5,"error_absolute":0.25,"reached":true}}"#
    );
    assert_eq!(json(None), r#"{"simplification":null}"#);
}

#[test]
fn the_tsdf_floor_policy() {
    let body = |floor: &str| {
        let data = encode_base64(&vec![0u8; 4 * 32 * 32 * 32]);
        format!(r#"{{"tsdf": {{"dims": [32,32,32], "data_base64": "{data}"{floor}}}}}"#)
    };
    let mode = |b: String| match job_from_json(b.as_bytes(), 4).unwrap().input {
        ScanInput::Scan { floor, .. } => floor,
        other => panic!("{other:?}"),
    };
    assert_eq!(mode(body("")), FloorMode::Remove);
    assert_eq!(mode(body(r#", "floor": "keep""#)), FloorMode::Keep);
    assert_eq!(mode(body(r#", "floor": "remove""#)), FloorMode::Remove);
    let e = job_from_json(body(r#", "floor": "maybe""#).as_bytes(), 4).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Invalid);
    assert!(e.message.starts_with("tsdf.floor: must be"), "{e}");
    // A .sdf body takes it from the query.
    let (o, f, fl) = sdf_query(&q(&[("floor", "keep"), ("resolution", "64")])).unwrap();
    assert_eq!(
        (o.resolution, f, fl),
        (64, MeshFormat::Ply, FloorMode::Keep)
    );
    assert_eq!(sdf_query(&[]).unwrap().2, FloorMode::Remove);
    let e = sdf_query(&q(&[("floor", "yes")])).unwrap_err();
    assert!(e.message.starts_with("floor: must be"), "{e}");
    let e = sdf_query(&q(&[("flor", "keep")])).unwrap_err();
    assert!(e.message.contains("and floor"), "{e}");
}

#[test]
fn a_json_body_takes_options_from_the_query_too() {
    let data = encode_base64(&vec![0u8; 4 * 32 * 32 * 32]);
    let body = |extra: &str| {
        format!(r#"{{"tsdf": {{"dims": [32,32,32], "data_base64": "{data}"{extra}}}"#)
    };
    let with = |b: String, pairs: &[(&str, &str)]| {
        let query = QueryOptions::parse(&q(pairs))?;
        job_from_json_and_query(b.as_bytes(), 4, &query)
    };
    // The query fills in what the body leaves out.
    let job = with(
        body(r#"}, "options": {"resolution": 64}"#),
        &[("format", "usdz"), ("k", "2"), ("floor", "keep")],
    )
    .unwrap();
    assert_eq!(
        (job.format, job.options.resolution, job.options.k),
        (MeshFormat::Usdz, 64, 2)
    );
    assert!(matches!(
        job.input,
        ScanInput::Scan {
            floor: FloorMode::Keep,
            ..
        }
    ));
    // The same value in both places is fine; different values are refused, naming both.
    let job = with(body(r#"}, "options": {"k": 2}"#), &[("k", "2")]).unwrap();
    assert_eq!(job.options.k, 2);
    let e = with(body(r#"}, "options": {"k": 2}"#), &[("k", "4")]).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Invalid);
    assert!(
        e.message
            .starts_with("options.k: 2 here but 4 in the query parameter k"),
        "{e}"
    );
    let e = with(body(r#", "floor": "remove"}"#), &[("floor", "keep")]).unwrap_err();
    assert!(e.message.starts_with("tsdf.floor: "), "{e}");
    // A bad query value names the query parameter, not the body's field.
    let e = with(body("}"), &[("resolution", "33")]).unwrap_err();
    assert!(e.message.starts_with("resolution: "), "{e}");
    let e = with(body("}"), &[("format", "stl")]).unwrap_err();
    assert!(e.message.starts_with("format: must be one of"), "{e}");
    let e = with(body("}"), &[("floor", "up")]).unwrap_err();
    assert!(e.message.starts_with("floor: must be"), "{e}");
    // No query: the body alone, as job_from_json.
    assert_eq!(
        with(body("}"), &[]).unwrap().format,
        job_from_json(body("}").as_bytes(), 4).unwrap().format
    );
}
