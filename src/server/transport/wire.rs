//! The HTTP wire format: completion options from query parameters or JSON, the JSON
//! request bodies, and the JSON answer (which the browser viewer in `src/web/` reads).
//! See `docs/openapi.yaml` for the schema.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::decode::{
    DepthImage, EmptyMode, EncodedMesh, FramesSpec, RawFrame, decode_base64, encode_base64,
    frame_from_box, parse_convention, parse_empty_mode, parse_floor, parse_format, parse_sdf_file,
    parse_up, partial_scan, pipeline_error, tsdf_from_le_bytes,
};
use super::job::{Job, Outcome, ScanInput};
use crate::capture::FloorMode;
use crate::mesh::MeshFormat;
use crate::mesh::simplify::SimplifyReport;
use crate::pipeline::CompletionOptions;
use crate::scan::Intrinsics;
use crate::server::error::ApiError;
pub use crate::server::error::ErrorJson;

/// Completion options as they arrive (every field optional; defaults: format ply,
/// resolution 128, k 3, nothing extra).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptionsJson {
    /// `ply`, `obj`, `glb` or `usdz`.
    pub format: Option<String>,
    /// 32, 64 or 128.
    pub resolution: Option<usize>,
    /// Also return the coarse 32³ mesh.
    pub include_coarse: Option<bool>,
    /// Also return the retrieved shapes' meshes.
    pub include_neighbours: Option<bool>,
    /// Also return the observed input surface.
    pub include_input: Option<bool>,
    /// Neighbours to retrieve (1..=10).
    pub k: Option<usize>,
    /// Simplify the final mesh to at most this many triangles (12..=2000000).
    pub max_triangles: Option<usize>,
    /// The simplification's error bound relative to the mesh's extent, in (0, 1]
    /// (default 0.01); only with `max_triangles`.
    pub max_simplify_error: Option<f32>,
}

/// The names of the options (query parameters and JSON fields).
pub const OPTION_NAMES: [&str; 8] = [
    "format",
    "resolution",
    "include_coarse",
    "include_neighbours",
    "include_input",
    "k",
    "max_triangles",
    "max_simplify_error",
];

impl OptionsJson {
    /// Reads options from URL query pairs (`?format=glb&resolution=64&include_coarse`);
    /// a flag without a value means true. Unknown names and bad values are
    /// [`crate::server::error::ErrorKind::Invalid`] naming the parameter.
    pub fn from_query(pairs: &[(String, String)]) -> Result<Self, ApiError> {
        let mut o = OptionsJson::default();
        for (k, v) in pairs {
            let flag = |v: &str| -> Result<bool, ApiError> {
                match v.to_ascii_lowercase().as_str() {
                    "" | "true" | "1" | "yes" => Ok(true),
                    "false" | "0" | "no" => Ok(false),
                    _ => Err(ApiError::invalid(format!("must be true or false, got {v:?}")).at(k)),
                }
            };
            let number = |v: &str| -> Result<usize, ApiError> {
                v.parse::<usize>().map_err(|_| {
                    ApiError::invalid(format!("must be a non-negative integer, got {v:?}")).at(k)
                })
            };
            match k.as_str() {
                "format" => o.format = Some(v.clone()),
                "resolution" => o.resolution = Some(number(v)?),
                "k" => o.k = Some(number(v)?),
                "max_triangles" => o.max_triangles = Some(number(v)?),
                "max_simplify_error" => {
                    o.max_simplify_error = Some(v.parse::<f32>().map_err(|_| {
                        ApiError::invalid(format!("must be a number, got {v:?}")).at(k)
                    })?)
                }
                "include_coarse" => o.include_coarse = Some(flag(v)?),
                "include_neighbours" => o.include_neighbours = Some(flag(v)?),
                "include_input" => o.include_input = Some(flag(v)?),
                _ => {
                    return Err(ApiError::invalid(format!(
                        "unknown query parameter {k:?}; the options are {} (and floor, \
                         remove or keep)",
                        OPTION_NAMES.join(", ")
                    )));
                }
            }
        }
        Ok(o)
    }

    /// These options with those of the query string ([`QueryOptions`]) filled in: an
    /// option given in both places must have the same value (else
    /// [`crate::server::error::ErrorKind::Invalid`] naming `options.NAME`).
    pub fn merged_with(&self, query: &OptionsJson) -> Result<OptionsJson, ApiError> {
        let at = |name: &str| format!("options.{name}");
        Ok(OptionsJson {
            format: merge(&self.format, &query.format, &at("format"), "format")?,
            resolution: merge(
                &self.resolution,
                &query.resolution,
                &at("resolution"),
                "resolution",
            )?,
            include_coarse: merge(
                &self.include_coarse,
                &query.include_coarse,
                &at("include_coarse"),
                "include_coarse",
            )?,
            include_neighbours: merge(
                &self.include_neighbours,
                &query.include_neighbours,
                &at("include_neighbours"),
                "include_neighbours",
            )?,
            include_input: merge(
                &self.include_input,
                &query.include_input,
                &at("include_input"),
                "include_input",
            )?,
            k: merge(&self.k, &query.k, &at("k"), "k")?,
            max_triangles: merge(
                &self.max_triangles,
                &query.max_triangles,
                &at("max_triangles"),
                "max_triangles",
            )?,
            max_simplify_error: merge(
                &self.max_simplify_error,
                &query.max_simplify_error,
                &at("max_simplify_error"),
                "max_simplify_error",
            )?,
        })
    }

    /// The checked options and mesh format; errors name the field under `path` (empty
    /// for query parameters, `options` for a JSON body).
    pub fn resolve(&self, path: &str) -> Result<(CompletionOptions, MeshFormat), ApiError> {
        let d = CompletionOptions::default();
        let opts = CompletionOptions {
            resolution: self.resolution.unwrap_or(d.resolution),
            include_coarse: self.include_coarse.unwrap_or(d.include_coarse),
            include_neighbours: self.include_neighbours.unwrap_or(d.include_neighbours),
            include_input: self.include_input.unwrap_or(d.include_input),
            include_df: d.include_df,
            k: self.k.unwrap_or(d.k),
            max_triangles: self.max_triangles,
            max_simplify_error: self.max_simplify_error,
        };
        opts.validate().map_err(|e| pipeline_error(e, path))?;
        let format = match &self.format {
            Some(f) => parse_format(f).map_err(|e| {
                let field = if path.is_empty() {
                    "format".to_string()
                } else {
                    format!("{path}.format")
                };
                e.at(&field)
            })?,
            None => MeshFormat::default(),
        };
        Ok((opts, format))
    }
}

/// A value given in the JSON body (at `path`) and/or as the query parameter `name`:
/// either one, or both when they agree.
fn merge<T: Clone + PartialEq + std::fmt::Debug>(
    body: &Option<T>,
    query: &Option<T>,
    path: &str,
    name: &str,
) -> Result<Option<T>, ApiError> {
    match (body, query) {
        (Some(b), Some(q)) if b != q => Err(ApiError::invalid(format!(
            "{b:?} here but {q:?} in the query parameter {name}; give it once (or the same \
             value in both)"
        ))
        .at(path)),
        (Some(b), _) => Ok(Some(b.clone())),
        (None, q) => Ok(q.clone()),
    }
}

/// The query string of `POST /v1/complete`, for either body: the options
/// ([`OptionsJson::from_query`]) and the floor policy (`floor=remove|keep`), as given.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct QueryOptions {
    /// The options.
    pub options: OptionsJson,
    /// `floor`, checked (`remove` or `keep`).
    pub floor: Option<String>,
}

impl QueryOptions {
    /// Reads the query pairs; bad names and values name the parameter. The options are
    /// also checked on their own (so that a bad value names the query parameter, not
    /// the body's field).
    pub fn parse(pairs: &[(String, String)]) -> Result<Self, ApiError> {
        let mut floor = None;
        let mut rest = Vec::with_capacity(pairs.len());
        for (k, v) in pairs {
            if k == "floor" {
                parse_floor(v).map_err(|e| e.at("floor"))?;
                floor = Some(v.clone());
            } else {
                rest.push((k.clone(), v.clone()));
            }
        }
        let options = OptionsJson::from_query(&rest)?;
        options.resolve("")?;
        Ok(QueryOptions { options, floor })
    }
}

/// A world box in JSON.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxJson {
    /// Minimum corner.
    pub origin: Vec<f32>,
    /// Side lengths.
    pub size: Vec<f32>,
}

/// A TSDF in JSON.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TsdfJson {
    /// `[32, 32, 32]`.
    pub dims: Vec<usize>,
    /// Little-endian f32 voxels, x fastest, base64.
    pub data_base64: String,
    /// Optional world box of the grid (the mesh then comes back in world units).
    #[serde(rename = "box")]
    pub world_box: Option<BoxJson>,
    /// `remove` (default) or `keep`: the floor under the object in the grid.
    pub floor: Option<String>,
}

/// Pinhole intrinsics in JSON: [`Intrinsics`] itself, read through this serde remote
/// definition (so that no copy is made by hand) with unknown fields refused.
#[derive(Debug, Clone, Copy, Deserialize)]
// `expecting`: the remote type would otherwise name itself `Intrinsics` in errors.
#[serde(
    remote = "Intrinsics",
    deny_unknown_fields,
    expecting = "struct IntrinsicsJson"
)]
pub struct IntrinsicsJson {
    /// Image width (pixels).
    pub width: usize,
    /// Image height (pixels).
    pub height: usize,
    /// Focal length x (pixels).
    pub fx: f32,
    /// Focal length y (pixels).
    pub fy: f32,
    /// Principal point x.
    pub cx: f32,
    /// Principal point y.
    pub cy: f32,
}

/// One depth frame in JSON: exactly one of the depth fields, and the pose.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameJson {
    /// A 16-bit grayscale PNG, base64.
    pub depth_png_base64: Option<String>,
    /// `width · height` little-endian u16, row-major, base64.
    pub depth_u16_base64: Option<String>,
    /// `width · height` little-endian f32 metres, row-major, base64 (ARKit).
    pub depth_f32_base64: Option<String>,
    /// Camera-to-world, 16 values row-major.
    pub pose: Vec<f32>,
    /// Optional colour image of the frame, a PNG or JPEG, base64 (every frame or none).
    pub color_base64: Option<String>,
}

/// Intrinsics as an optional JSON value (`color_intrinsics`).
#[derive(Debug, Clone, Deserialize)]
pub struct IntrinsicsValue(#[serde(with = "IntrinsicsJson")] pub Intrinsics);

/// Depth frames in JSON.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FramesJson {
    /// The camera.
    #[serde(with = "IntrinsicsJson")]
    pub intrinsics: Intrinsics,
    /// Raw units per metre (default 1000).
    pub depth_scale: Option<f32>,
    /// Cut-off in metres (default none).
    pub depth_max: Option<f32>,
    /// World box of the grid; estimated from the points when absent.
    #[serde(rename = "box")]
    pub world_box: Option<BoxJson>,
    /// `auto` (default: decided per capture), `unknown` or `free`.
    pub empty_pixels: Option<String>,
    /// `opencv` (default), `opengl` or `arkit`.
    pub camera_convention: Option<String>,
    /// The world's up axis, 3 values along ±x, ±y or ±z (default `[0, 1, 0]`).
    pub up: Option<Vec<f32>>,
    /// `remove` (default) or `keep`.
    pub floor: Option<String>,
    /// The colour images' camera when it is not the depth camera (default: colour
    /// registered to depth).
    pub color_intrinsics: Option<IntrinsicsValue>,
    /// Depth-camera to colour-camera coordinates, 16 values row-major, rigid, in the
    /// camera convention's axes (default: the identity).
    pub depth_to_color: Option<Vec<f32>>,
    /// The frames.
    pub frames: Vec<FrameJson>,
}

/// The JSON body of `POST /v1/complete`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompleteRequestJson {
    /// A TSDF (give this or `frames`).
    pub tsdf: Option<TsdfJson>,
    /// Depth frames (give this or `tsdf`).
    pub frames: Option<FramesJson>,
    /// Options.
    #[serde(default)]
    pub options: OptionsJson,
}

/// Parses JSON with the failing field's path in the message: a syntax error is
/// [`crate::server::error::ErrorKind::Malformed`] (400), a value that does not fit the schema
/// [`crate::server::error::ErrorKind::Invalid`] (422).
pub fn parse_json<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, ApiError> {
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let value: T = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        match inner.classify() {
            serde_json::error::Category::Data => {
                let path = if path == "." {
                    "body".to_string()
                } else {
                    path
                };
                ApiError::invalid(inner.to_string()).at(&path)
            }
            _ => ApiError::malformed(format!("not valid JSON: {inner}")).at("body"),
        }
    })?;
    de.end()
        .map_err(|e| ApiError::malformed(format!("not valid JSON: {e}")).at("body"))?;
    Ok(value)
}

/// Decodes a `POST /v1/complete` JSON body into a job (no query string).
pub fn job_from_json(bytes: &[u8], max_frames: usize) -> Result<Job, ApiError> {
    job_from_json_and_query(bytes, max_frames, &QueryOptions::default())
}

/// Decodes a `POST /v1/complete` JSON body with the options of its query string into a
/// job: the query fills in what the body's `options` (and `tsdf.floor` /
/// `frames.floor` for `floor`) leave out; a value given in both must agree.
pub fn job_from_json_and_query(
    bytes: &[u8],
    max_frames: usize,
    query: &QueryOptions,
) -> Result<Job, ApiError> {
    let req: CompleteRequestJson = parse_json(bytes)?;
    let (options, format) = req
        .options
        .merged_with(&query.options)?
        .resolve("options")?;
    let input = match (req.tsdf, req.frames) {
        (Some(mut t), None) => {
            t.floor = merge(&t.floor, &query.floor, "tsdf.floor", "floor")?;
            let data = decode_base64(&t.data_base64, "tsdf.data_base64")?;
            let grid = tsdf_from_le_bytes(&t.dims, &data, "tsdf", "data_base64")?;
            let frame = match &t.world_box {
                Some(b) => Some(frame_from_box(&b.origin, &b.size, "tsdf.box")?),
                None => None,
            };
            let floor = match &t.floor {
                Some(f) => parse_floor(f).map_err(|e| e.at("tsdf.floor"))?,
                None => FloorMode::Remove,
            };
            ScanInput::Scan {
                scan: partial_scan(grid, frame, "tsdf")?,
                floor,
            }
        }
        (None, Some(mut f)) => {
            f.floor = merge(&f.floor, &query.floor, "frames.floor", "floor")?;
            frames_input(f, max_frames)?
        }
        (Some(_), Some(_)) => {
            return Err(ApiError::invalid("give either tsdf or frames, not both").at("body"));
        }
        (None, None) => {
            return Err(ApiError::invalid("give a tsdf or frames").at("body"));
        }
    };
    Ok(Job {
        input,
        options,
        format,
    })
}

fn frames_input(f: FramesJson, max_frames: usize) -> Result<ScanInput, ApiError> {
    let empty = match &f.empty_pixels {
        Some(s) => parse_empty_mode(s).map_err(|e| e.at("frames.empty_pixels"))?,
        None => EmptyMode::Auto,
    };
    let mut spec = FramesSpec::new(
        f.intrinsics,
        f.depth_scale,
        f.depth_max,
        f.world_box
            .as_ref()
            .map(|b| (b.origin.as_slice(), b.size.as_slice())),
        empty,
        "frames",
    )?;
    if let Some(c) = &f.camera_convention {
        spec.convention = parse_convention(c).map_err(|e| e.at("frames.camera_convention"))?;
    }
    if let Some(u) = &f.up {
        spec.up = parse_up(u, "frames.up")?;
    }
    if let Some(fl) = &f.floor {
        spec.floor = parse_floor(fl).map_err(|e| e.at("frames.floor"))?;
    }
    spec.set_color_camera(
        f.color_intrinsics.as_ref().map(|i| i.0),
        f.depth_to_color.as_deref(),
    )?;
    super::decode::check_frame_count(f.frames.len(), max_frames, "frames.frames")?;
    let frames = f
        .frames
        .into_iter()
        .enumerate()
        .map(|(n, fr)| {
            let path = format!("frames.frames[{n}]");
            let (image, depth_field) = match (
                fr.depth_png_base64,
                fr.depth_u16_base64,
                fr.depth_f32_base64,
            ) {
                (Some(p), None, None) => (
                    DepthImage::Png(decode_base64(&p, &format!("{path}.depth_png_base64"))?),
                    "depth_png_base64",
                ),
                (None, Some(u), None) => (
                    DepthImage::U16Le(decode_base64(&u, &format!("{path}.depth_u16_base64"))?),
                    "depth_u16_base64",
                ),
                (None, None, Some(f)) => (
                    DepthImage::F32Le(decode_base64(&f, &format!("{path}.depth_f32_base64"))?),
                    "depth_f32_base64",
                ),
                _ => {
                    return Err(ApiError::invalid(
                        "give exactly one of depth_png_base64, depth_u16_base64 and \
                             depth_f32_base64",
                    )
                    .at(&path));
                }
            };
            let color = match &fr.color_base64 {
                Some(c) => Some(decode_base64(c, &format!("{path}.color_base64"))?),
                None => None,
            };
            Ok(RawFrame {
                image,
                pose: fr.pose,
                path,
                depth_field,
                color,
                color_field: "color_base64",
            })
        })
        .collect::<Result<Vec<_>, ApiError>>()?;
    Ok(ScanInput::Frames {
        spec,
        frames,
        path: "frames.frames".into(),
    })
}

/// The query of a `.sdf` body: the options ([`OptionsJson::from_query`]) and the floor
/// policy (`floor=remove|keep`, remove unless set).
pub fn sdf_query(
    pairs: &[(String, String)],
) -> Result<(CompletionOptions, MeshFormat, FloorMode), ApiError> {
    let query = QueryOptions::parse(pairs)?;
    let floor = match &query.floor {
        Some(f) => parse_floor(f).map_err(|e| e.at("floor"))?,
        None => FloorMode::Remove,
    };
    let (options, format) = query.options.resolve("")?;
    Ok((options, format, floor))
}

/// Decodes a `.sdf` body (options and floor policy from the query, [`sdf_query`]) into
/// a job.
pub fn job_from_sdf(
    bytes: &[u8],
    options: CompletionOptions,
    format: MeshFormat,
    floor: FloorMode,
) -> Result<Job, ApiError> {
    let grid = parse_sdf_file(bytes, "body")?;
    Ok(Job {
        input: ScanInput::Scan {
            scan: partial_scan(grid, None, "body")?,
            floor,
        },
        options,
        format,
    })
}

/// A mesh in the JSON answer.
#[derive(Debug, Clone, Serialize)]
pub struct MeshJson {
    /// `ply`, `obj`, `glb` or `usdz`.
    pub format: &'static str,
    /// MIME type of the decoded data.
    pub content_type: &'static str,
    /// The encoded mesh, base64.
    pub data_base64: String,
    /// Vertex count.
    pub vertices: usize,
    /// Triangle count.
    pub triangles: usize,
}

impl From<&EncodedMesh> for MeshJson {
    fn from(m: &EncodedMesh) -> Self {
        MeshJson {
            format: m.format.name(),
            content_type: m.format.content_type(),
            data_base64: encode_base64(&m.data),
            vertices: m.vertices,
            triangles: m.triangles,
        }
    }
}

/// A retrieved shape in the JSON answer.
#[derive(Debug, Clone, Serialize)]
pub struct NeighbourJson {
    /// Index in the database.
    pub index: usize,
    /// Shape id.
    pub id: String,
    /// Class.
    pub class: String,
    /// Embedding distance.
    pub distance: f32,
    /// Its mesh (with `include_neighbours`), else null.
    pub mesh: Option<MeshJson>,
}

/// A box in the JSON answer.
#[derive(Debug, Clone, Serialize)]
pub struct BoxOutJson {
    /// Minimum corner.
    pub origin: [f32; 3],
    /// Side lengths.
    pub size: [f32; 3],
}

/// The removed floor in the JSON answer.
#[derive(Debug, Clone, Serialize)]
pub struct FloorJson {
    /// The plane `[nx, ny, nz, d]` with `n · p + d = 0` in the client's world (`n` = up;
    /// for a TSDF without a box, the object frame).
    pub plane: [f32; 4],
    /// Height of the plane along up (`-d`).
    pub height: f32,
    /// Readings within this distance above the plane (metres) counted as floor; for a
    /// TSDF, the half thickness of the contact layer removed with it.
    pub tolerance: f32,
    /// Readings dropped over all frames (on the floor or below it; 0 for a TSDF).
    pub removed_points: usize,
    /// TSDF voxels changed to free or unknown (0 for depth frames).
    pub changed_voxels: usize,
}

/// What the capture stage took empty depth pixels for, in the JSON answer.
#[derive(Debug, Clone, Serialize)]
pub struct EmptyPixelsJson {
    /// The policy asked for: `auto` (the default), `unknown` or `free`.
    pub requested: &'static str,
    /// The policy applied: `unknown` or `free`.
    pub applied: &'static str,
    /// Share of the sampled readings outside the object's box grown by 2 voxels of the
    /// 32³ grid (`auto` takes the capture for a segmented object up to 1 %).
    pub background_share: f32,
    /// Whether a floor was found (a background by itself).
    pub floor: bool,
}

/// The weak observations one level of a capture turned unknown, in the JSON answer.
#[derive(Debug, Clone, Serialize)]
pub struct WeakJson {
    /// The level (grid side: 32, 64 or 128).
    pub level: usize,
    /// Small isolated pieces of fused surface removed.
    pub components: usize,
    /// Their voxels, now unknown.
    pub voxels: usize,
}

/// Stage times in the JSON answer (milliseconds; null for a stage that did not run).
#[derive(Debug, Clone, Default, Serialize)]
pub struct TimingsJson {
    /// Decoding and fusing depth frames.
    pub fuse: Option<f64>,
    /// Looking for (and removing) the floor of a TSDF (`floor` remove).
    pub floor: Option<f64>,
    /// Heading estimate and turn into the canonical frame (`serve --heading estimate`).
    pub heading: Option<f64>,
    /// Classifier on the input.
    pub classify: Option<f64>,
    /// 3D-EPN.
    pub predict: Option<f64>,
    /// k-NN retrieval.
    pub retrieve: Option<f64>,
    /// Synthesis to 64³.
    pub synthesize_64: Option<f64>,
    /// Synthesis to 128³.
    pub synthesize_128: Option<f64>,
    /// Isosurface extraction.
    pub mesh: Option<f64>,
    /// The answer turned back into the scan's frame (`serve --heading estimate`).
    pub heading_restore: Option<f64>,
    /// The returned meshes put in GPU order (and the final one simplified with
    /// `max_triangles`).
    pub optimize: Option<f64>,
    /// The whole request on the server (queueing, decoding, encoding included).
    pub total: f64,
}

/// The JSON answer of `POST /v1/complete` (with `Accept: application/json`).
#[derive(Debug, Clone, Serialize)]
pub struct CompleteResponseJson {
    /// Resolution of `mesh`.
    pub resolution: usize,
    /// Format of every mesh.
    pub format: &'static str,
    /// The completed mesh.
    pub mesh: MeshJson,
    /// The coarse 32³ mesh (with `include_coarse`), else null.
    pub coarse_mesh: Option<MeshJson>,
    /// The observed input surface (with `include_input`), else null.
    pub input_mesh: Option<MeshJson>,
    /// The most probable class.
    pub class: String,
    /// Class → probability.
    pub class_probabilities: BTreeMap<String, f32>,
    /// Retrieved shapes, nearest first.
    pub neighbours: Vec<NeighbourJson>,
    /// Stage times.
    pub timings_ms: TimingsJson,
    /// Observed voxels of the (fused) input.
    pub known_voxels: usize,
    /// Depth frames fused (0 for a TSDF).
    pub frames: usize,
    /// Whether a floor was found and removed (its readings before fusion for depth
    /// frames, its voxels for a TSDF).
    pub floor_removed: bool,
    /// The removed floor, else null.
    pub floor: Option<FloorJson>,
    /// The object's box estimated from the points (client's world; the grid covers it
    /// with the 3-voxel margin), null when the request named the box or sent a TSDF.
    pub estimated_box: Option<BoxOutJson>,
    /// What empty depth pixels were taken for, null for a TSDF.
    pub empty_pixels: Option<EmptyPixelsJson>,
    /// Per level fused, the weakly supported observations (a sensor's strays: small
    /// isolated pieces of surface) turned unknown; empty for a TSDF.
    pub weak_observations: Vec<WeakJson>,
    /// What the simplification of `mesh` did ([`SimplificationJson`]), null without
    /// `max_triangles`.
    #[serde(serialize_with = "simplification_json")]
    pub simplification: Option<SimplifyReport>,
    /// How the mesh's vertices were coloured; only present when the frames carried
    /// colour images.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub color: Option<ColorJson>,
}

/// How the answer's vertices got their colour ([`crate::mesh::color::PaintReport`]).
#[derive(Debug, Clone, Serialize)]
pub struct ColorJson {
    /// Coloured from the fused colour (seen by the frames).
    pub seen_vertices: usize,
    /// Given the colour of the nearest seen vertex of their connected part.
    pub carried_vertices: usize,
    /// Of parts no frame saw: neutral grey.
    pub grey_vertices: usize,
}

/// The simplification in the JSON answer: [`SimplifyReport`] itself, written through
/// this serde remote definition (so that no copy is made by hand), less
/// `attribute_aware`.
#[derive(Debug, Clone, Serialize)]
#[serde(remote = "SimplifyReport")]
pub struct SimplificationJson {
    /// The budget asked for.
    pub max_triangles: usize,
    /// The error bound used (relative to the mesh's extent).
    pub max_error: f32,
    /// Triangles of the marching-cubes mesh.
    pub triangles_before: usize,
    /// Triangles of the returned mesh.
    pub triangles_after: usize,
    /// Vertices of the marching-cubes mesh.
    pub vertices_before: usize,
    /// Vertices of the returned mesh.
    pub vertices_after: usize,
    /// The surface's deviation, relative to the mesh's extent (0: nothing collapsed).
    pub error: f32,
    /// The same in the mesh's units (world units with a box, else the object frame).
    pub error_absolute: f32,
    /// Whether the mesh fits the budget; false when the error bound stopped first.
    pub reached: bool,
    /// Whether the normals were weighed: not on the wire.
    #[serde(skip)]
    pub attribute_aware: bool,
}

/// Writes the optional simplification of the answer as [`SimplificationJson`] (or null).
fn simplification_json<S: serde::Serializer>(
    r: &Option<SimplifyReport>,
    s: S,
) -> Result<S::Ok, S::Error> {
    #[derive(Serialize)]
    struct Report(#[serde(with = "SimplificationJson")] SimplifyReport);
    r.map(Report).serialize(s)
}

impl CompleteResponseJson {
    /// The answer for an outcome; `total_ms` is the request's server time.
    pub fn new(o: &Outcome, total_ms: f64) -> Self {
        let mut t = TimingsJson {
            total: total_ms,
            ..Default::default()
        };
        for &(name, ms) in &o.timings {
            let slot = match name {
                "fuse" => &mut t.fuse,
                "floor" => &mut t.floor,
                "heading" => &mut t.heading,
                "heading_restore" => &mut t.heading_restore,
                "classify" => &mut t.classify,
                "predict" => &mut t.predict,
                "retrieve" => &mut t.retrieve,
                "synthesize_64" => &mut t.synthesize_64,
                "synthesize_128" => &mut t.synthesize_128,
                "mesh" => &mut t.mesh,
                "optimize" => &mut t.optimize,
                _ => continue,
            };
            *slot = Some(ms);
        }
        CompleteResponseJson {
            resolution: o.resolution,
            format: o.format.name(),
            mesh: (&o.mesh).into(),
            coarse_mesh: o.coarse_mesh.as_ref().map(Into::into),
            input_mesh: o.input_mesh.as_ref().map(Into::into),
            class: o.class.clone(),
            class_probabilities: o.class_probabilities.iter().cloned().collect(),
            neighbours: o
                .neighbours
                .iter()
                .map(|n| NeighbourJson {
                    index: n.index,
                    id: n.id.clone(),
                    class: n.class.clone(),
                    distance: n.distance,
                    mesh: n.mesh.as_ref().map(Into::into),
                })
                .collect(),
            timings_ms: t,
            known_voxels: o.known_voxels,
            frames: o.frames,
            floor_removed: o.floor.is_some(),
            floor: o.floor.map(|f| FloorJson {
                plane: [f.normal[0], f.normal[1], f.normal[2], f.offset],
                height: f.height,
                tolerance: f.tolerance,
                removed_points: f.removed_points,
                changed_voxels: f.changed_voxels,
            }),
            estimated_box: o.estimated_box.map(|b| BoxOutJson {
                origin: b.origin,
                size: b.size,
            }),
            empty_pixels: o.empty.map(|d| EmptyPixelsJson {
                requested: d.requested.name(),
                applied: d.applied.name(),
                background_share: d.background_share,
                floor: d.floor,
            }),
            weak_observations: o
                .weak
                .iter()
                .map(|w| WeakJson {
                    level: w.level,
                    components: w.components,
                    voxels: w.voxels,
                })
                .collect(),
            simplification: o.simplification,
            color: o.color.map(|c| ColorJson {
                seen_vertices: c.seen,
                carried_vertices: c.carried,
                grey_vertices: c.grey,
            }),
        }
    }
}

#[cfg(test)]
mod tests;
