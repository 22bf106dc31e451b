use super::*;

fn spec(w: usize, h: usize) -> FramesSpec {
    let intr = Intrinsics {
        width: w,
        height: h,
        fx: 50.0,
        fy: 50.0,
        cx: (w as f32 - 1.0) / 2.0,
        cy: (h as f32 - 1.0) / 2.0,
    };
    FramesSpec::new(intr, None, Some(4.0), None, EmptyMode::Unknown, "frames").unwrap()
}

fn png16(w: u32, h: u32, px: &[u16]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Sixteen);
    let mut wr = enc.write_header().unwrap();
    let be: Vec<u8> = px.iter().flat_map(|v| v.to_be_bytes()).collect();
    wr.write_image_data(&be).unwrap();
    wr.finish().unwrap();
    out
}

#[test]
fn base64_and_formats() {
    assert_eq!(decode_base64("AAEC", "x").unwrap(), vec![0, 1, 2]);
    assert_eq!(decode_base64("AAE", "x").unwrap(), vec![0, 1]);
    let e = decode_base64("***", "tsdf.data_base64").unwrap_err();
    assert_eq!(e.kind, ErrorKind::Malformed);
    assert!(e.message.starts_with("tsdf.data_base64: "), "{e}");
    assert_eq!(encode_base64(&[0, 1]), "AAE=");
    assert_eq!(parse_format("GLB").unwrap(), MeshFormat::Glb);
    assert!(
        parse_format("stl")
            .unwrap_err()
            .message
            .contains("ply, obj, glb, usdz")
    );
    let mut m = Mesh::new();
    let a = m.push_vertex([0.0, 0.0, 0.0]);
    let b = m.push_vertex([1.0, 0.0, 0.0]);
    let c = m.push_vertex([0.0, 1.0, 0.0]);
    m.push_triangle(a, b, c);
    let ply = encode_mesh(MeshFormat::Ply, &m);
    assert!(ply.data.starts_with(b"ply\n"));
    assert_eq!((ply.vertices, ply.triangles), (3, 1));
    assert!(encode_mesh(MeshFormat::Glb, &m).data.starts_with(b"glTF"));
    assert_eq!(parse_format("usdz").unwrap(), MeshFormat::Usdz);
    assert!(
        encode_mesh(MeshFormat::Usdz, &m)
            .data
            .starts_with(b"PK\x03\x04")
    );
    let obj = String::from_utf8(encode_mesh(MeshFormat::Obj, &m).data).unwrap();
    assert_eq!(obj.lines().filter(|l| l.starts_with("f ")).count(), 1);
}

#[test]
fn tsdf_bytes_and_files() {
    let g = Grid::cube(32, 1.5f32);
    let bytes: Vec<u8> = g.data().iter().flat_map(|v| v.to_le_bytes()).collect();
    let back = tsdf_from_le_bytes(&[32, 32, 32], &bytes, "tsdf", "data_base64").unwrap();
    assert_eq!(back.data(), g.data());
    let e = tsdf_from_le_bytes(&[32, 32, 32], &bytes[..100], "tsdf", "data_base64").unwrap_err();
    assert_eq!(e.kind, ErrorKind::Malformed);
    assert!(e.message.starts_with("tsdf.data_base64: 100 bytes"), "{e}");
    let e = tsdf_from_le_bytes(&[16, 16, 16], &bytes, "tsdf", "data_base64").unwrap_err();
    assert_eq!(e.kind, ErrorKind::Invalid);
    assert!(e.message.starts_with("tsdf.dims:"), "{e}");
    let e = tsdf_from_values(&[32, 32], vec![], "tsdf", "values").unwrap_err();
    assert!(e.message.contains("3 values"), "{e}");
    let e = tsdf_from_values(&[32, 32, 32], vec![0.0; 5], "tsdf", "values").unwrap_err();
    assert!(e.message.starts_with("tsdf.values: 5 values"), "{e}");

    let file = crate::grid::io::encode_grid(&g);
    assert_eq!(parse_sdf_file(&file, "body").unwrap().dims(), [32, 32, 32]);
    let e = parse_sdf_file(&file[..file.len() - 3], "body").unwrap_err();
    assert_eq!(e.kind, ErrorKind::Malformed);
    assert!(e.message.contains("truncated"), "{e}");
    let mut nan = file.clone();
    nan[24..28].copy_from_slice(&f32::NAN.to_le_bytes());
    assert_eq!(
        parse_sdf_file(&nan, "body").unwrap_err().kind,
        ErrorKind::Invalid
    );
    let mut inf = g.clone();
    inf.data_mut()[7] = f32::INFINITY;
    let e = partial_scan(inf, None, "tsdf").unwrap_err();
    assert!(e.message.starts_with("tsdf.data: voxel (7, 0, 0)"), "{e}");
}

#[test]
fn boxes_spec_and_poses() {
    let f = frame_from_box(&[1.0, 2.0, 3.0], &[2.0, 2.0, 2.0], "box").unwrap();
    let (corner, side) = f.world_cube();
    assert!((corner[0] - 1.0).abs() < 1e-6 && (corner[2] - 3.0).abs() < 1e-6);
    assert!((side - 2.0).abs() < 1e-6);
    let e = frame_from_box(&[0.0; 3], &[1.0, 0.0, 1.0], "frames.box").unwrap_err();
    assert!(e.message.starts_with("frames.box.size:"), "{e}");
    let e = frame_from_box(&[0.0; 2], &[1.0; 3], "frames.box").unwrap_err();
    assert!(
        e.message.starts_with("frames.box.origin: must have 3"),
        "{e}"
    );

    let bad = Intrinsics {
        fx: -1.0,
        ..Intrinsics::kinect()
    };
    let e = FramesSpec::new(bad, None, None, None, EmptyMode::Unknown, "frames").unwrap_err();
    assert!(e.message.starts_with("frames.intrinsics.fx: -1"), "{e}");
    let huge = Intrinsics {
        width: 16384,
        height: 16384,
        ..Intrinsics::kinect()
    };
    assert!(FramesSpec::new(huge, None, None, None, EmptyMode::Unknown, "f").is_err());
    let e = FramesSpec::new(
        Intrinsics::kinect(),
        Some(0.0),
        None,
        None,
        EmptyMode::Unknown,
        "frames",
    )
    .unwrap_err();
    assert!(e.message.starts_with("frames.depth_scale:"), "{e}");
    let s = FramesSpec::new(Intrinsics::kinect(), None, None, None, EmptyMode::Free, "f").unwrap();
    assert_eq!((s.depth_scale, s.depth_max), (1000.0, f32::INFINITY));

    let id = Pose::identity().to_row_major();
    assert!(decode_pose(&id, "p").is_ok());
    let e = decode_pose(&id[..12], "frames.frames[0].pose").unwrap_err();
    assert!(
        e.message.starts_with("frames.frames[0].pose: must have 16"),
        "{e}"
    );
    let mut scaled = id;
    scaled[0] = 2.0;
    let e = decode_pose(&scaled, "pose").unwrap_err();
    assert!(e.message.contains("rigid"), "{e}");
    let mut singular = id;
    singular[5] = 0.0;
    assert!(decode_pose(&singular, "pose").is_err());
    let mut bottom = id;
    bottom[12] = 1.0;
    assert!(
        decode_pose(&bottom, "pose")
            .unwrap_err()
            .message
            .contains("last row")
    );
}

#[test]
fn depth_images_decode_and_check() {
    let s = spec(4, 3);
    let px: Vec<u16> = (0..12).map(|i| 1000 + i).collect();
    let png = png16(4, 3, &px);
    let f = decode_depth(&s, &DepthImage::Png(png), "d").unwrap();
    assert_eq!(f, Depth::Raw(px.clone()));
    let raw: Vec<u8> = px.iter().flat_map(|v| v.to_le_bytes()).collect();
    assert_eq!(
        decode_depth(&s, &DepthImage::U16Le(raw.clone()), "d").unwrap(),
        Depth::Raw(px.clone())
    );
    let e = decode_depth(&s, &DepthImage::U16Le(raw[..20].to_vec()), "f.depth_u16").unwrap_err();
    assert_eq!(e.kind, ErrorKind::Invalid);
    assert!(e.message.starts_with("f.depth_u16: 20 bytes"), "{e}");
    let e = decode_depth(&s, &DepthImage::Png(png16(3, 4, &px)), "d").unwrap_err();
    assert!(e.message.contains("3×4"), "{e}");
    let e = decode_depth(&s, &DepthImage::Png(b"\x89PNG garbage".to_vec()), "d").unwrap_err();
    assert_eq!(e.kind, ErrorKind::Malformed);
    let mut eight = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut eight, 4, 3);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().unwrap();
        wr.write_image_data(&[7u8; 12]).unwrap();
    }
    let e = decode_depth(&s, &DepthImage::Png(eight), "d").unwrap_err();
    assert_eq!(e.kind, ErrorKind::Invalid);
    assert!(e.message.contains("16-bit grayscale"), "{e}");
}

#[test]
fn fuses_a_wall_and_estimates_its_box() {
    // A wall 1 m in front of an identity camera, seen by a 40×30 sensor.
    let s = spec(40, 30);
    let wall: Vec<u8> = std::iter::repeat_n(1000u16, 1200)
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let frame = RawFrame {
        image: DepthImage::U16Le(wall),
        pose: Pose::identity().to_row_major().to_vec(),
        path: "frames.frames[0]".into(),
        depth_field: "depth_u16",
        color: None,
        color_field: "color",
    };
    let never = AtomicBool::new(false);
    let fused = fuse_frames(s.clone(), std::slice::from_ref(&frame), 4, "frames", &never).unwrap();
    // The wall spans x, y in ±0.39 m × ±0.29 m at z = 1; the box is fitted to it.
    let c = fused.scan.frame().unwrap().world_center;
    assert!(
        c[0].abs() < 0.02 && c[1].abs() < 0.02 && (c[2] - 1.0).abs() < 1e-3,
        "{c:?}"
    );
    let b = fused.estimated_box.unwrap();
    assert!((b.size[0] - 0.78).abs() < 0.05, "{b:?}");
    assert!(fused.floor.is_none(), "a wall is no floor");
    assert_eq!(fused.frames, 1);
    assert!(fused.known_voxels > 1000, "{}", fused.known_voxels);
    // The surface is observed: some voxels are near zero distance, at every level.
    assert!(fused.scan.sdf().data().iter().any(|v| v.abs() < 0.5));
    assert_eq!(fused.scan.finest_observed(), 128);

    let e = fuse_frames(
        s.clone(),
        &[frame.clone(), frame.clone()],
        1,
        "frames.frames",
        &never,
    )
    .unwrap_err();
    assert!(e.message.starts_with("frames.frames: 2 frames"), "{e}");
    assert!(fuse_frames(s.clone(), &[], 4, "frames.frames", &never).is_err());
    let stop = AtomicBool::new(true);
    let e = fuse_frames(s.clone(), std::slice::from_ref(&frame), 4, "frames", &stop).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Timeout);
    let mut bad = frame.clone();
    bad.pose[3] = f32::NAN;
    let e = fuse_frames(s.clone(), &[bad], 4, "frames", &never).unwrap_err();
    assert!(e.message.starts_with("frames.frames[0].pose:"), "{e}");
    let empty = RawFrame {
        image: DepthImage::U16Le(vec![0; 2400]),
        ..frame.clone()
    };
    let e = fuse_frames(s.clone(), &[empty], 4, "frames.frames", &never).unwrap_err();
    assert!(
        e.message.starts_with("frames.frames: the frames have 0"),
        "{e}"
    );
    assert!(e.message.contains("too few"), "{e}");

    // Float metres: negative depths are refused with the pixel; a wrong size names
    // the field.
    let mut metres: Vec<u8> = std::iter::repeat_n(1.0f32, 1200)
        .flat_map(|v| v.to_le_bytes())
        .collect();
    metres[4 * 41..4 * 42].copy_from_slice(&(-2.0f32).to_le_bytes());
    let neg = RawFrame {
        image: DepthImage::F32Le(metres.clone()),
        depth_field: "depth_f32_base64",
        ..frame.clone()
    };
    let e = fuse_frames(s.clone(), &[neg], 4, "frames.frames", &never).unwrap_err();
    assert!(
        e.message
            .starts_with("frames.frames[0].depth_f32_base64: pixel (1, 1) is -2"),
        "{e}"
    );
    let short = RawFrame {
        image: DepthImage::F32Le(metres[..400].to_vec()),
        depth_field: "depth_f32_base64",
        ..frame
    };
    let e = fuse_frames(s, &[short], 4, "frames.frames", &never).unwrap_err();
    assert!(
        e.message
            .starts_with("frames.frames[0].depth_f32_base64: 400 bytes"),
        "{e}"
    );
    assert!(parse_up(&[0.0, 0.0, 2.0], "up").unwrap() == UpAxis::PosZ);
    let e = parse_up(&[0.0, 1.0], "frames.up").unwrap_err();
    assert!(e.message.starts_with("frames.up: must have 3"), "{e}");
    let e = parse_up(&[0.3, 1.0, 0.0], "frames.up").unwrap_err();
    assert!(e.message.starts_with("frames.up: must point along"), "{e}");
    assert!(parse_convention("ARKit").unwrap() == CameraConvention::OpenGl);
    assert!(parse_convention("vulkan").is_err());
    assert!(parse_floor("keep").unwrap() == FloorMode::Keep);
    assert!(parse_floor("maybe").is_err());
}
