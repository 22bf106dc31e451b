//! Trigger Rally's cars: a `.vehicle` file (XML) names the body model of each `part`
//! (`model`, `scale`, `orientation` as a w, x, y, z quaternion) and the wheels
//! (`pos`, `radius`, in the part's frame) with one wheel model for all
//! (`genparams wheelmodel`). The car is the body (scaled, turned) plus a wheel at every
//! wheel position, the wheel model centred and scaled so that its radius (the larger
//! half-extent across its axle, x) is the wheel's `radius`. The result is in the
//! game's frame: metres, x right, y forward, z up. Models are Wavefront OBJ.
//! Imports: `mesh`.

use anyhow::{Context, Result, bail};

use super::markup::{elements, numbers};
use crate::mesh::Mesh;
use crate::mesh::io::parse_obj;

/// One part of a vehicle: its model, scale, turn and wheels.
#[derive(Debug, Clone, PartialEq)]
pub struct RallyPart {
    pub model: String,
    pub scale: f32,
    /// Unit quaternion (w, x, y, z).
    pub orientation: [f32; 4],
    /// Wheels: centre and radius.
    pub wheels: Vec<([f32; 3], f32)>,
}

/// A parsed `.vehicle` file.
#[derive(Debug, Clone, PartialEq)]
pub struct RallyVehicle {
    pub name: String,
    /// `type` (`car` for the cars).
    pub kind: String,
    pub wheel_model: Option<String>,
    pub parts: Vec<RallyPart>,
}

fn vector(
    attrs: &std::collections::BTreeMap<String, String>,
    key: &str,
    n: usize,
) -> Result<Option<Vec<f32>>> {
    match attrs.get(key) {
        None => Ok(None),
        Some(s) => match numbers(s) {
            Some(v) if v.len() == n => Ok(Some(v)),
            _ => bail!("{key}={s:?} is not {n} finite numbers"),
        },
    }
}

/// Parses a `.vehicle` file. Errors name the element and attribute.
pub fn parse_vehicle(text: &str) -> Result<RallyVehicle> {
    let vehicle = elements(text, "vehicle");
    let Some((_, v)) = vehicle.first() else {
        bail!("no <vehicle> element");
    };
    let wheel_model = elements(text, "genparams")
        .first()
        .and_then(|(_, g)| g.get("wheelmodel").cloned());
    let mut parts: Vec<(usize, RallyPart)> = Vec::new();
    for (at, p) in elements(text, "part") {
        let model = p.get("model").cloned().context("<part> has no model")?;
        let scale = match vector(&p, "scale", 1).context("<part>")? {
            Some(s) if s[0] > 0.0 => s[0],
            Some(s) => bail!("<part model={model:?}>: scale {} must be positive", s[0]),
            None => 1.0,
        };
        let orientation = match vector(&p, "orientation", 4).context("<part>")? {
            None => [1.0, 0.0, 0.0, 0.0],
            Some(q) => {
                let n = q.iter().map(|x| x * x).sum::<f32>().sqrt();
                if n < 1e-6 {
                    bail!("<part model={model:?}>: orientation is a zero quaternion");
                }
                [q[0] / n, q[1] / n, q[2] / n, q[3] / n]
            }
        };
        parts.push((
            at,
            RallyPart {
                model,
                scale,
                orientation,
                wheels: Vec::new(),
            },
        ));
    }
    if parts.is_empty() {
        bail!("no <part> element");
    }
    for (at, w) in elements(text, "wheel") {
        let pos = vector(&w, "pos", 3)
            .context("<wheel>")?
            .context("<wheel> has no pos")?;
        let radius = vector(&w, "radius", 1)
            .context("<wheel>")?
            .context("<wheel> has no radius")?[0];
        if radius <= 0.0 {
            bail!("<wheel>: radius {radius} must be positive");
        }
        // A wheel belongs to the part it is written in (the last one opened before it).
        let Some(part) = parts.iter_mut().rev().find(|(p, _)| *p < at) else {
            bail!("<wheel> outside a <part>");
        };
        part.1.wheels.push(([pos[0], pos[1], pos[2]], radius));
    }
    if parts.iter().any(|(_, p)| !p.wheels.is_empty()) && wheel_model.is_none() {
        bail!("the vehicle has wheels but <genparams> names no wheelmodel");
    }
    Ok(RallyVehicle {
        name: v.get("name").cloned().unwrap_or_default(),
        kind: v.get("type").cloned().unwrap_or_default(),
        wheel_model,
        parts: parts.into_iter().map(|(_, p)| p).collect(),
    })
}

/// `q · p · q⁻¹` for a unit quaternion (w, x, y, z).
fn rotate(q: [f32; 4], p: [f32; 3]) -> [f32; 3] {
    let [w, x, y, z] = q;
    let u = [x, y, z];
    let c = crate::vec3::cross(u, p);
    let t = [2.0 * c[0], 2.0 * c[1], 2.0 * c[2]];
    let c2 = crate::vec3::cross(u, t);
    [0, 1, 2].map(|i| p[i] + w * t[i] + c2[i])
}

/// Builds the car: every part's body and its wheels (see the module docs). `read`
/// returns a file of the vehicle's folder by name.
pub fn assemble(v: &RallyVehicle, read: &mut dyn FnMut(&str) -> Result<Vec<u8>>) -> Result<Mesh> {
    let mut out = Mesh::new();
    let wheel = match &v.wheel_model {
        None => None,
        Some(name) => {
            let w = parse_obj(&read(name)?).with_context(|| format!("{name}: parsing the OBJ"))?;
            let (lo, hi) = w
                .bounds()
                .with_context(|| format!("{name}: the wheel has no vertices"))?;
            let r = 0.5 * (hi[1] - lo[1]).max(hi[2] - lo[2]);
            if !(r > 1e-9) {
                bail!("{name}: the wheel model is flat");
            }
            let c = [0, 1, 2].map(|i| 0.5 * (lo[i] + hi[i]));
            Some((w, c, r))
        }
    };
    for part in &v.parts {
        let mut body = parse_obj(&read(&part.model)?)
            .with_context(|| format!("{}: parsing the OBJ", part.model))?;
        body.normals.clear();
        body.transform(|p| rotate(part.orientation, p.map(|x| x * part.scale)));
        out.append(&body);
        if let Some((w, c, r)) = &wheel {
            for &(pos, radius) in &part.wheels {
                let mut m = w.clone();
                m.normals.clear();
                let s = radius / r;
                m.transform(|p| [0, 1, 2].map(|i| (p[i] - c[i]) * s + pos[i]));
                out.append(&m);
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const VEHICLE: &str = r#"<?xml version="1.0" ?>
<vehicle name="Test" class="WRC" type="car">
  <genparams mass="1400.0" wheelmodel="w.obj" wheelscale="0.033" />
  <!-- <wheel pos="9, 9, 9" radius="1" /> -->
  <part name="body" pos="0.0, 0.0, 0.1" orientation="1.0, 0.0, 0.0, 0.0" model="b.obj" scale="0.01">
    <wheel pos="0.5, 1.0, -0.2" radius="0.25" />
    <wheel pos="-0.5, -1.0, -0.2" radius="0.25" />
  </part>
</vehicle>"#;

    #[test]
    fn parses_and_assembles_body_and_wheels() {
        let v = parse_vehicle(VEHICLE).unwrap();
        assert_eq!(v.kind, "car");
        assert_eq!(v.wheel_model.as_deref(), Some("w.obj"));
        assert_eq!(v.parts.len(), 1);
        assert_eq!(
            v.parts[0].wheels.len(),
            2,
            "the commented wheel is not read"
        );
        // Body: a 200 × 400 × 100 box (centimetres), scale 0.01; wheel: radius 10 about x.
        let body = "v -100 -200 0\nv 100 -200 0\nv 100 200 0\nv -100 200 100\nf 1 2 3\nf 1 3 4\n";
        let wheel = "v -3 -10 -10\nv 3 10 10\nv 3 -10 10\nf 1 2 3\n";
        let mut read = |name: &str| -> Result<Vec<u8>> {
            match name {
                "b.obj" => Ok(body.as_bytes().to_vec()),
                "w.obj" => Ok(wheel.as_bytes().to_vec()),
                _ => bail!("{name}: no such file"),
            }
        };
        let m = assemble(&v, &mut read).unwrap();
        assert_eq!(m.triangle_count(), 2 + 2);
        let (lo, hi) = m.bounds().unwrap();
        assert!((hi[1] - 2.0).abs() < 1e-5 && (lo[1] + 2.0).abs() < 1e-5);
        // The wheels: radius 0.25 about their centres, 0.2 below the body's origin.
        assert!((lo[2] + 0.45).abs() < 1e-5, "{lo:?}");
        let w0 = &m.positions[4..7];
        assert!((w0[0][0] - (0.5 - 0.075)).abs() < 1e-5, "{w0:?}");
        assert!((w0[1][1] - 1.25).abs() < 1e-5, "{w0:?}");
    }

    #[test]
    fn quaternion_turns_and_bad_files() {
        let q = [
            std::f32::consts::FRAC_1_SQRT_2,
            0.0,
            0.0,
            std::f32::consts::FRAC_1_SQRT_2,
        ];
        let p = rotate(q, [1.0, 0.0, 0.0]);
        assert!((p[0]).abs() < 1e-6 && (p[1] - 1.0).abs() < 1e-6, "{p:?}");
        assert!(
            parse_vehicle("<car/>")
                .unwrap_err()
                .to_string()
                .contains("<vehicle>")
        );
        let no_wheelmodel =
            r#"<vehicle><part model="b.obj"><wheel pos="0,0,0" radius="1"/></part></vehicle>"#;
        assert!(
            parse_vehicle(no_wheelmodel)
                .unwrap_err()
                .to_string()
                .contains("wheelmodel")
        );
        let bad_pos = r#"<vehicle><genparams wheelmodel="w"/><part model="b.obj"><wheel pos="0,0" radius="1"/></part></vehicle>"#;
        let e = format!("{:#}", parse_vehicle(bad_pos).unwrap_err());
        assert!(e.contains("pos") && e.contains("3 finite numbers"), "{e}");
    }
}
