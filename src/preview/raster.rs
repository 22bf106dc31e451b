//! Z-buffered triangle rasterisation of meshes (software, deferred shading).

use super::PreviewError;
use super::camera::{Camera, NEAR, Shading, View};
use super::image::Image;
use super::shade::{BACK_COLOUR, Lights, SURFACE_COLOUR, linear, resolve};
use crate::mesh::Mesh;
use crate::vec3::{add, cross, dot, normalize_or_zero, scale, sub};

/// A vertex normal is used at a corner only when it is within this angle's cosine of
/// the face normal (~50°); sharper corners take the face normal, so boxes stay boxes.
const CREASE_COS: f32 = 0.64;

const BACKGROUND: u8 = 0;
const FRONT: u8 = 1;
const BACK: u8 = 2;

/// Renders a mesh given in the object frame: z-buffered, Lambert-shaded with two
/// lights and an ambient term. Both sides of every triangle are drawn; the back side
/// (seen through holes of open meshes, or on inward-facing triangles) gets a warmer
/// tint. Fails on an invalid view or mesh (out-of-range index, non-finite vertex).
/// Triangles reaching behind a perspective camera (or projecting to non-finite
/// screen positions) are skipped.
pub fn render_mesh(mesh: &Mesh, view: &View) -> Result<Image, PreviewError> {
    mesh.validate()?;
    let cam = Camera::new(view)?;
    let (w, h) = (cam.w, cam.h);
    let screen: Vec<([f32; 2], f32)> = mesh.positions.iter().map(|&p| cam.project(p)).collect();
    let vnormals = match view.shading {
        Shading::Smooth => vertex_normals(mesh),
        Shading::Flat => Vec::new(),
    };

    let mut depth = vec![f32::NEG_INFINITY; w * h];
    let mut normal = vec![[0f32; 3]; w * h];
    let mut material = vec![BACKGROUND; w * h];

    for t in &mesh.triangles {
        let idx = [t[0] as usize, t[1] as usize, t[2] as usize];
        let p = idx.map(|i| mesh.positions[i]);
        let s = idx.map(|i| screen[i]);
        let offscreen = s
            .iter()
            .any(|v| !(v.0[0].is_finite() && v.0[1].is_finite()));
        if offscreen || (!cam.ortho && s.iter().any(|v| v.1.is_nan() || v.1 <= NEAR)) {
            continue;
        }
        let face = normalize_or_zero(cross(sub(p[1], p[0]), sub(p[2], p[0])));
        if face == [0.0; 3] {
            continue;
        }
        let centroid = scale(add(add(p[0], p[1]), p[2]), 1.0 / 3.0);
        let front = dot(face, cam.towards_eye(centroid)) >= 0.0;
        let sign = if front { 1.0 } else { -1.0 };
        let corner = |k: usize| -> [f32; 3] {
            match vnormals.get(idx[k]) {
                Some(&n) if dot(n, face) > CREASE_COS => n,
                _ => face,
            }
        };
        let cn = [corner(0), corner(1), corner(2)];
        let flat = vnormals.is_empty();

        let [a, b, c] = [s[0].0, s[1].0, s[2].0];
        let area = edge(a, b, c);
        if area.is_nan() || area.abs() <= 1e-12 {
            continue;
        }
        let inv_area = 1.0 / area;
        let x0 = a[0].min(b[0]).min(c[0]).floor().max(0.0) as usize;
        let y0 = a[1].min(b[1]).min(c[1]).floor().max(0.0) as usize;
        let x1 = (a[0].max(b[0]).max(c[0]).ceil().min(w as f32) as usize).min(w);
        let y1 = (a[1].max(b[1]).max(c[1]).ceil().min(h as f32) as usize).min(h);
        let d = [s[0].1, s[1].1, s[2].1];
        for y in y0..y1 {
            let py = y as f32 + 0.5;
            for x in x0..x1 {
                let q = [x as f32 + 0.5, py];
                let l0 = edge(b, c, q) * inv_area;
                let l1 = edge(c, a, q) * inv_area;
                let l2 = edge(a, b, q) * inv_area;
                if l0 < 0.0 || l1 < 0.0 || l2 < 0.0 {
                    continue;
                }
                // A depth key that is linear in screen space; larger is nearer.
                let (key, wts) = if cam.ortho {
                    (-(l0 * d[0] + l1 * d[1] + l2 * d[2]), [l0, l1, l2])
                } else {
                    let (u0, u1, u2) = (l0 / d[0], l1 / d[1], l2 / d[2]);
                    let inv = u0 + u1 + u2;
                    (inv, [u0 / inv, u1 / inv, u2 / inv])
                };
                let i = y * w + x;
                if key <= depth[i] {
                    continue;
                }
                depth[i] = key;
                material[i] = if front { FRONT } else { BACK };
                normal[i] = if flat {
                    scale(face, sign)
                } else {
                    let n = add(
                        add(scale(cn[0], wts[0]), scale(cn[1], wts[1])),
                        scale(cn[2], wts[2]),
                    );
                    let n = normalize_or_zero(n);
                    scale(if n == [0.0; 3] { face } else { n }, sign)
                };
            }
        }
    }

    let lights = Lights::new(&cam);
    let (bg, fr, bk) = (
        linear(view.background),
        linear(SURFACE_COLOUR),
        linear(BACK_COLOUR),
    );
    let buf: Vec<[f32; 3]> = (0..w * h)
        .map(|i| match material[i] {
            FRONT => lights.shade(normal[i], fr),
            BACK => lights.shade(normal[i], bk),
            _ => bg,
        })
        .collect();
    let ss = view.supersample as usize;
    Ok(Image {
        width: view.width,
        height: view.height,
        rgb: resolve(&buf, view.width as usize, view.height as usize, ss),
    })
}

/// Twice the signed area of the screen triangle `(a, b, q)`.
#[inline]
fn edge(a: [f32; 2], b: [f32; 2], q: [f32; 2]) -> f32 {
    (b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0])
}

/// The mesh's own normals when it has a complete, finite set; otherwise normals of
/// its triangles weighted by the corner angle (independent of how faces are split
/// into triangles, so a box corner gets the exact diagonal).
fn vertex_normals(mesh: &Mesh) -> Vec<[f32; 3]> {
    if mesh.normals.len() == mesh.positions.len()
        && mesh.normals.iter().all(|n| n.iter().all(|v| v.is_finite()))
    {
        return mesh.normals.iter().map(|&n| normalize_or_zero(n)).collect();
    }
    let mut n = vec![[0f32; 3]; mesh.positions.len()];
    for t in &mesh.triangles {
        let p = [0, 1, 2].map(|k| mesh.positions[t[k] as usize]);
        let f = normalize_or_zero(cross(sub(p[1], p[0]), sub(p[2], p[0])));
        for k in 0..3 {
            let e1 = normalize_or_zero(sub(p[(k + 1) % 3], p[k]));
            let e2 = normalize_or_zero(sub(p[(k + 2) % 3], p[k]));
            let angle = dot(e1, e2).clamp(-1.0, 1.0).acos();
            let v = t[k] as usize;
            n[v] = add(n[v], scale(f, angle));
        }
    }
    n.into_iter().map(normalize_or_zero).collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::preview::camera::Projection;

    /// An axis-aligned box with 8 shared corners and outward (counter-clockwise) faces.
    pub(crate) fn box_mesh(lo: [f32; 3], hi: [f32; 3]) -> Mesh {
        let mut m = Mesh::new();
        for k in 0..8 {
            m.push_vertex([
                if k & 1 == 0 { lo[0] } else { hi[0] },
                if k & 2 == 0 { lo[1] } else { hi[1] },
                if k & 4 == 0 { lo[2] } else { hi[2] },
            ]);
        }
        let quads = [
            [0, 2, 3, 1], // z = lo
            [4, 5, 7, 6], // z = hi
            [0, 1, 5, 4], // y = lo
            [2, 6, 7, 3], // y = hi
            [0, 4, 6, 2], // x = lo
            [1, 3, 7, 5], // x = hi
        ];
        for q in quads {
            m.push_triangle(q[0], q[1], q[2]);
            m.push_triangle(q[0], q[2], q[3]);
        }
        m
    }

    /// A UV sphere with outward triangles.
    pub(crate) fn sphere_mesh(c: [f32; 3], r: f32, rings: u32, segments: u32) -> Mesh {
        let mut m = Mesh::new();
        for i in 0..=rings {
            let th = std::f32::consts::PI * i as f32 / rings as f32;
            for j in 0..segments {
                let ph = 2.0 * std::f32::consts::PI * j as f32 / segments as f32;
                m.push_vertex([
                    c[0] + r * th.sin() * ph.cos(),
                    c[1] + r * th.cos(),
                    c[2] + r * th.sin() * ph.sin(),
                ]);
            }
        }
        for i in 0..rings {
            for j in 0..segments {
                let a = i * segments + j;
                let b = i * segments + (j + 1) % segments;
                let (c2, d2) = (a + segments, b + segments);
                m.push_triangle(a, b, d2);
                m.push_triangle(a, d2, c2);
            }
        }
        m
    }

    #[test]
    fn box_covers_the_centre_and_leaves_the_corners() {
        let view = View::default();
        let img = render_mesh(&box_mesh([8.0; 3], [24.0; 3]), &view).unwrap();
        assert_eq!((img.width, img.height), (256, 256));
        let centre = img.pixel(128, 128).unwrap();
        assert_ne!(centre, view.background);
        for (x, y) in [(0, 0), (255, 0), (0, 255), (255, 255), (5, 128)] {
            assert_eq!(img.pixel(x, y).unwrap(), view.background, "({x}, {y})");
        }
        // Three faces are visible with three different brightnesses: top, front, side.
        let top = img.pixel(128, 70).unwrap();
        let left = img.pixel(95, 160).unwrap();
        let right = img.pixel(165, 160).unwrap();
        assert!(
            top != left && left != right && top != right,
            "{top:?} {left:?} {right:?}"
        );
        for px in [top, left, right] {
            assert_ne!(px, view.background);
        }
    }

    #[test]
    fn flipped_box_shows_its_back_tint_and_flat_matches_smooth_on_boxes() {
        let view = View::default();
        let b = box_mesh([8.0; 3], [24.0; 3]);
        let mut inv = b.clone();
        for t in &mut inv.triangles {
            t.swap(1, 2);
        }
        let front = render_mesh(&b, &view).unwrap();
        let back = render_mesh(&inv, &view).unwrap();
        let (f, k) = (
            front.pixel(128, 128).unwrap(),
            back.pixel(128, 128).unwrap(),
        );
        assert!(k[0] > k[2] && f[2] > f[0], "front {f:?} back {k:?}");
        // The crease rule makes smooth shading of a shared-corner box flat.
        let flat = render_mesh(
            &b,
            &View {
                shading: Shading::Flat,
                ..view
            },
        )
        .unwrap();
        let diff = flat
            .rgb
            .iter()
            .zip(&front.rgb)
            .filter(|(a, b)| a != b)
            .count();
        assert!(diff < flat.rgb.len() / 100, "{diff}");
    }

    #[test]
    fn nearer_surfaces_hide_farther_ones() {
        // A small box in front of (towards the camera) a big one; swap the draw order.
        let view = View {
            projection: Projection::Orthographic { half_height: 21.0 },
            ..View::default()
        };
        let mut a = box_mesh([6.0; 3], [26.0; 3]);
        let mut small = box_mesh([14.0; 3], [18.0; 3]);
        for p in &mut small.positions {
            // Move it out along the view direction towards the camera.
            let cam = Camera::new(&view).unwrap();
            *p = add(*p, scale(cam.forward, -25.0));
        }
        let mut b = small.clone();
        b.append(&a);
        a.append(&small);
        let ia = render_mesh(&a, &view).unwrap();
        let ib = render_mesh(&b, &view).unwrap();
        assert_eq!(ia, ib);
    }

    #[test]
    fn geometry_behind_the_camera_is_skipped_and_huge_values_are_harmless() {
        let view = View::default();
        let cam = Camera::new(&view).unwrap();
        let mut m = box_mesh([8.0; 3], [24.0; 3]);
        let reference = render_mesh(&m, &view).unwrap();
        // A triangle through the eye and one at 1e30: neither may change the picture.
        let behind = add(cam.eye, scale(cam.forward, -5.0));
        let a = m.push_vertex(behind);
        let b = m.push_vertex([16.0, 16.0, 16.0]);
        let c = m.push_vertex(add(behind, [1.0, 0.0, 0.0]));
        m.push_triangle(a, b, c);
        let d = m.push_vertex([1e30, 1e30, -1e30]);
        let e = m.push_vertex([-1e30, 1e30, 1e30]);
        m.push_triangle(b, d, e);
        for v in [view, View::orthographic()] {
            let img = render_mesh(&m, &v).unwrap();
            let base = render_mesh(&box_mesh([8.0; 3], [24.0; 3]), &v).unwrap();
            assert_eq!(img.pixel(0, 0), base.pixel(0, 0));
            if v == view {
                // Perspective: the through-the-eye triangle is skipped entirely.
                let diff = img
                    .rgb
                    .iter()
                    .zip(&reference.rgb)
                    .filter(|(x, y)| x != y)
                    .count();
                assert!(diff < 200, "{diff}");
            }
        }
    }

    #[test]
    fn bad_meshes_are_errors_and_empty_meshes_render_background() {
        let mut m = box_mesh([8.0; 3], [24.0; 3]);
        m.triangles.push([0, 1, 99]);
        assert!(render_mesh(&m, &View::default()).is_err());
        let img = render_mesh(&Mesh::new(), &View::with_size(16, 8)).unwrap();
        assert!(img.rgb.chunks(3).all(|p| p == View::default().background));
        assert!(render_mesh(&Mesh::new(), &View::with_size(0, 8)).is_err());
    }
}
