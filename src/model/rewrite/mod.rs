//! A load-time rewrite of the ONNX graph that computes the same function faster in
//! tract: every strided `ConvTranspose` becomes its sub-pixel (phase) convolutions and
//! an interleave. The committed files stay as they are; [`super::GraphForm::AsExported`]
//! skips the rewrite.
//!
//! Why: tract runs a `ConvTranspose` as one matrix product (every input voxel times
//! every kernel tap) followed by `DeconvSum`, a scatter-add of those products into the
//! output, and on the committed EPN the scatter took as long as the products. Along an
//! axis of stride `s`, the outputs `o = s·m + r` of one phase `r` depend on the inputs
//! through the kernel taps `k ≡ r + pad_begin (mod s)` only: an ordinary convolution of
//! the input with those taps (flipped, with their own pads). The `s^d` phase
//! convolutions do exactly the multiplications of the transposed one, with no scatter;
//! their outputs are interleaved by `Unsqueeze`, `Concat` (one axis at a time) and a
//! `Reshape` to `[1, C, s·n, …]`. With stride 1 the single phase is the whole output.
//!
//! A node is rewritten only when the result is exact: group 1, dilations 1, no
//! `output_padding`, no `output_shape`, no `auto_pad`, the weight an f32 initializer,
//! every phase of every axis with the same number of outputs and non-negative pads,
//! opset ≥ 13 (`Unsqueeze` with axes as an input). Anything else is left to tract.

use tract_onnx::pb;
use tract_onnx::pb::tensor_proto::DataType;

use super::ModelError;
use super::onnx_build::{attr_int, attr_ints};

/// One phase along one axis: the kernel taps in the order the convolution reads the
/// input, and the convolution's pads.
#[derive(Debug, Clone, PartialEq)]
struct AxisPhase {
    taps: Vec<usize>,
    pad_begin: usize,
    pad_end: usize,
}

/// The phases `r = 0 … s−1` of one axis of a transposed convolution (kernel `k`,
/// stride `s`, pads `pb`/`pe`), or `None` when one cannot be an ordinary convolution
/// with the same output length for every phase.
fn axis_phases(k: i64, s: i64, pb: i64, pe: i64) -> Option<Vec<AxisPhase>> {
    if k < 1 || s < 1 || pb < 0 || pe < 0 || (k - pb - pe).rem_euclid(s) != 0 {
        return None;
    }
    // The output length is s·(n − 1) + k − pb − pe = s·(n + extra).
    let extra = (k - pb - pe) / s - 1;
    (0..s)
        .map(|r| {
            let c = r + pb;
            // Taps k = s·t + c within [0, k), for the input index i = m − t.
            let t_min = -c.div_euclid(s);
            let t_max = (k - 1 - c).div_euclid(s);
            let pad_end = extra - t_min;
            if t_max < t_min || t_max < 0 || pad_end < 0 {
                return None;
            }
            Some(AxisPhase {
                taps: (t_min..=t_max)
                    .rev()
                    .map(|t| (s * t + c) as usize)
                    .collect(),
                pad_begin: t_max as usize,
                pad_end: pad_end as usize,
            })
        })
        .collect()
}

fn ints(node: &pb::NodeProto, name: &str) -> Option<Vec<i64>> {
    node.attribute
        .iter()
        .find(|a| a.name == name)
        .map(|a| a.ints.clone())
}

fn int(node: &pb::NodeProto, name: &str) -> Option<i64> {
    node.attribute.iter().find(|a| a.name == name).map(|a| a.i)
}

fn f32_values(t: &pb::TensorProto) -> Option<Vec<f32>> {
    if t.data_type != DataType::Float as i32 || t.data_location == Some(1) {
        return None;
    }
    let n: i64 = t.dims.iter().product();
    let v: Vec<f32> = if !t.raw_data.is_empty() {
        t.raw_data
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect()
    } else {
        t.float_data.clone()
    };
    (v.len() as i64 == n).then_some(v)
}

fn node(op: &str, name: String, inputs: &[&str], attrs: Vec<pb::AttributeProto>) -> pb::NodeProto {
    pb::NodeProto {
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: vec![name.clone()],
        name,
        op_type: op.into(),
        attribute: attrs,
        ..Default::default()
    }
}

fn init(name: String, data_type: DataType, dims: Vec<i64>, raw_data: Vec<u8>) -> pb::TensorProto {
    pb::TensorProto {
        name,
        dims,
        data_type: data_type as i32,
        raw_data,
        ..Default::default()
    }
}

fn i64_init(name: String, v: &[i64]) -> pb::TensorProto {
    let raw = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    init(name, DataType::Int64, vec![v.len() as i64], raw)
}

/// How the phases of one `ConvTranspose` are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Layout {
    /// One convolution per phase, each with its own pads: exactly the transposed
    /// convolution's multiplications.
    Separate,
    /// One convolution for all phases (their kernels stacked as output channels over a
    /// common window), then a depth-to-space and a crop: one padding and one im2col
    /// instead of `s^d`, at the price of the window's zero taps (phases of unequal tap
    /// counts) and a border of extra outputs. Better for few output channels, where a
    /// phase alone fills little of tract's matrix-product tiles and the im2col costs
    /// as much as the product.
    Merged,
}

/// The stacked output channels up to which [`Layout::Merged`] is used.
const MERGED_MAX_CHANNELS: usize = 128;

/// A `ConvTranspose` that can be rewritten: its weight and its phases per axis.
struct Deconv<'a> {
    node: &'a pb::NodeProto,
    weight: Vec<f32>,
    cin: usize,
    cout: usize,
    kernel: Vec<usize>,
    strides: Vec<usize>,
    axes: Vec<Vec<AxisPhase>>,
    /// The bias's values when the node has one and it is an f32 initializer.
    bias: Option<Vec<f32>>,
}

impl<'a> Deconv<'a> {
    fn parse(n: &'a pb::NodeProto, weights: &[pb::TensorProto]) -> Option<Self> {
        let ok = |a: &str| {
            matches!(
                a,
                "kernel_shape" | "strides" | "pads" | "dilations" | "group" | "output_padding"
            )
        };
        if n.output.len() != 1 || n.input.len() < 2 || !n.attribute.iter().all(|a| ok(&a.name)) {
            return None;
        }
        let w = weights.iter().find(|t| t.name == n.input[1])?;
        let weight = f32_values(w)?;
        let d = w.dims.len().checked_sub(2).filter(|&d| d >= 1)?;
        let kernel: Vec<i64> = w.dims[2..].to_vec();
        let get = |name: &str, default: i64, len: usize| {
            ints(n, name).unwrap_or_else(|| vec![default; len])
        };
        let strides = get("strides", 1, d);
        let pads = get("pads", 0, 2 * d);
        if int(n, "group").unwrap_or(1) != 1
            || ints(n, "kernel_shape").is_some_and(|k| k != kernel)
            || get("dilations", 1, d).iter().any(|&v| v != 1)
            || get("output_padding", 0, d).iter().any(|&v| v != 0)
            || strides.len() != d
            || pads.len() != 2 * d
            // Stride 1 everywhere: a single phase, a convolution over an input padded by
            // k − 1, mostly zeros on the small grids where it occurs; tract's own is better.
            || strides.iter().all(|&s| s == 1)
            || w.dims.iter().any(|&v| v < 1)
        {
            return None;
        }
        let axes = (0..d)
            .map(|j| axis_phases(kernel[j], strides[j], pads[j], pads[d + j]))
            .collect::<Option<_>>()?;
        let bias = n
            .input
            .get(2)
            .and_then(|b| weights.iter().find(|t| &t.name == b))
            .and_then(f32_values);
        Some(Deconv {
            node: n,
            weight,
            bias,
            cin: w.dims[0] as usize,
            cout: w.dims[1] as usize,
            kernel: kernel.iter().map(|&k| k as usize).collect(),
            strides: strides.iter().map(|&s| s as usize).collect(),
            axes,
        })
    }

    fn out(&self) -> &str {
        &self.node.output[0]
    }

    fn phases(&self) -> usize {
        self.strides.iter().product()
    }

    /// The phase index `p` (row-major over the axes, the last fastest) per axis.
    fn phase(&self, p: usize) -> Vec<usize> {
        let mut r = vec![0; self.strides.len()];
        let mut rest = p;
        for j in (0..r.len()).rev() {
            r[j] = rest % self.strides[j];
            rest /= self.strides[j];
        }
        r
    }

    /// Weight rows of one phase, `[cout, cin, lens…]`, as little-endian bytes: tap
    /// `(j_1, …)` of the window is the phase's tap `j`, zero beyond the phase's taps.
    fn phase_weight(&self, r: &[usize], lens: &[usize], out: &mut Vec<u8>) {
        let d = lens.len();
        let kstride: Vec<usize> = (0..d)
            .map(|j| self.kernel[j + 1..].iter().product())
            .collect();
        let taps: usize = lens.iter().product();
        let ksize: usize = self.kernel.iter().product();
        for co in 0..self.cout {
            for ci in 0..self.cin {
                let base = (ci * self.cout + co) * ksize;
                for t in 0..taps {
                    let (mut rem, mut off) = (t, Some(0));
                    for j in (0..d).rev() {
                        let tap = self.axes[j][r[j]].taps.get(rem % lens[j]);
                        off = match (off, tap) {
                            (Some(o), Some(&k)) => Some(o + k * kstride[j]),
                            _ => None,
                        };
                        rem /= lens[j];
                    }
                    let v = off.map_or(0.0, |o| self.weight[base + o]);
                    out.extend_from_slice(&v.to_le_bytes());
                }
            }
        }
    }

    /// The node's bias input, when it has one.
    fn bias_input(&self) -> Option<&str> {
        self.node
            .input
            .get(2)
            .map(String::as_str)
            .filter(|b| !b.is_empty())
    }

    fn conv(
        &self,
        name: String,
        weight: &str,
        bias: Option<&str>,
        k: &[usize],
        pads: &[usize],
    ) -> pb::NodeProto {
        let d = k.len() as i64;
        let mut inputs = vec![self.node.input[0].as_str(), weight];
        inputs.extend(bias);
        let k: Vec<i64> = k.iter().map(|&v| v as i64).collect();
        let pads: Vec<i64> = pads.iter().map(|&v| v as i64).collect();
        node(
            "Conv",
            name,
            &inputs,
            vec![
                attr_ints("kernel_shape", &k),
                attr_ints("strides", &vec![1; d as usize]),
                attr_ints("pads", &pads),
                attr_ints("dilations", &vec![1; d as usize]),
                attr_int("group", 1),
            ],
        )
    }

    /// One convolution per phase.
    fn separate(
        &self,
        nodes: &mut Vec<pb::NodeProto>,
        inits: &mut Vec<pb::TensorProto>,
    ) -> Vec<String> {
        let out = self.out();
        (0..self.phases())
            .map(|p| {
                let r = self.phase(p);
                let ph: Vec<&AxisPhase> = r
                    .iter()
                    .enumerate()
                    .map(|(j, &r)| &self.axes[j][r])
                    .collect();
                let lens: Vec<usize> = ph.iter().map(|a| a.taps.len()).collect();
                let mut data = Vec::new();
                self.phase_weight(&r, &lens, &mut data);
                let wname = format!("{out}.phase{p}.weight");
                inits.push(init(
                    wname.clone(),
                    DataType::Float,
                    self.dims(self.cout, &lens),
                    data,
                ));
                let pads: Vec<usize> = ph
                    .iter()
                    .map(|a| a.pad_begin)
                    .chain(ph.iter().map(|a| a.pad_end))
                    .collect();
                let name = format!("{out}.phase{p}");
                nodes.push(self.conv(name.clone(), &wname, self.bias_input(), &lens, &pads));
                name
            })
            .collect()
    }

    fn dims(&self, rows: usize, lens: &[usize]) -> Vec<i64> {
        let mut dims = vec![rows as i64, self.cin as i64];
        dims.extend(lens.iter().map(|&l| l as i64));
        dims
    }

    /// One convolution for all phases, its channel blocks ordered so that a
    /// depth-to-space (`Reshape`, `Transpose`, `Reshape`) and one crop (`Slice`) give the
    /// output; `None` when the common window would need a negative pad or no such order
    /// exists (then the phases are computed [`Layout::Separate`]).
    fn merged(
        &self,
        nodes: &mut Vec<pb::NodeProto>,
        inits: &mut Vec<pb::TensorProto>,
    ) -> Option<()> {
        let out = self.out();
        let d = self.strides.len();
        // Per axis: phase r reads the inputs m + start_r … (its taps). The common window
        // is as long as the longest phase and starts `lo` (the lowest start) from its
        // output q; phase r's output m is at q = m + shift_r, shift_r = start_r − lo.
        // Interleaved with phase r at position rho_r, q·s + rho_r = s·m + r + crop: the
        // output is the interleave from `crop` on when rho is a permutation.
        let (mut lens, mut rhos, mut crops, mut crop_ends) = (vec![], vec![], vec![], vec![]);
        let (mut pb, mut pe) = (vec![], vec![]);
        for (phases, &s) in self.axes.iter().zip(&self.strides) {
            let s = s as i64;
            let start: Vec<i64> = phases.iter().map(|a| -(a.pad_begin as i64)).collect();
            let lo = *start.iter().min()?;
            let shift: Vec<i64> = start.iter().map(|&v| v - lo).collect();
            let len = phases.iter().map(|a| a.taps.len()).max()?;
            let max_shift = *shift.iter().max()?;
            // Output length n_p + max_shift = n + pb + pe − len + 1, where n_p − n is
            // the same for every phase: pad_end + t_min (see `axis_phases`).
            let a = &phases[0];
            let extra = a.pad_end as i64 + a.pad_begin as i64 - a.taps.len() as i64 + 1;
            let end = extra + max_shift + len as i64 - 1 + lo;
            if lo > 0 || end < 0 {
                return None;
            }
            let (crop, rho) = (0..=s * max_shift).find_map(|c| {
                let rho: Vec<i64> = (0..s).map(|r| r + c - s * shift[r as usize]).collect();
                let mut seen = vec![false; s as usize];
                rho.iter()
                    .all(|&p| {
                        (0..s).contains(&p) && !std::mem::replace(&mut seen[p as usize], true)
                    })
                    .then_some((c, rho))
            })?;
            pb.push((-lo) as usize);
            pe.push(end as usize);
            lens.push(len);
            rhos.push(rho);
            crops.push(crop);
            // The output ends s·max_shift − crop before the interleave's end.
            crop_ends.push(if crop == s * max_shift {
                i64::MAX
            } else {
                crop - s * max_shift
            });
        }
        let count = self.phases();
        // Channel block b holds the phase whose positions rho (per axis) are b's digits.
        let mut order = vec![0; count];
        for p in 0..count {
            let r = self.phase(p);
            let b = (0..d).fold(0, |b, j| b * self.strides[j] + rhos[j][r[j]] as usize);
            order[b] = p;
        }
        let mut data = Vec::new();
        for &p in &order {
            self.phase_weight(&self.phase(p), &lens, &mut data);
        }
        let wname = format!("{out}.phases.weight");
        inits.push(init(
            wname.clone(),
            DataType::Float,
            self.dims(count * self.cout, &lens),
            data,
        ));
        let bias = match (self.bias_input(), &self.bias) {
            (None, _) => None,
            (Some(_), None) => return None,
            (Some(_), Some(b)) => {
                let name = format!("{out}.phases.bias");
                let raw = (0..count)
                    .flat_map(|_| b.iter().flat_map(|v| v.to_le_bytes()))
                    .collect();
                inits.push(init(
                    name.clone(),
                    DataType::Float,
                    vec![(count * b.len()) as i64],
                    raw,
                ));
                Some(name)
            }
        };
        let all = format!("{out}.phases");
        pb.extend(pe);
        nodes.push(self.conv(all.clone(), &wname, bias.as_deref(), &lens, &pb));
        let mut konst = |name: &str, v: &[i64]| {
            let n = format!("{out}.{name}");
            inits.push(i64_init(n.clone(), v));
            n
        };
        let strides: Vec<i64> = self.strides.iter().map(|&s| s as i64).collect();
        let (zero, one, two, two_d) = (
            konst("0", &[0]),
            konst("1", &[1]),
            konst("2", &[2]),
            konst("2d", &[2 + d as i64]),
        );
        let mut mid = strides.clone();
        mid.push(self.cout as i64);
        let mid = konst("strides_channels", &mid);
        let channels = konst("channels", &[self.cout as i64]);
        let factors = konst("strides", &strides);
        let (crop_starts, crop_ends, crop_axes) = (
            konst("crop_starts", &crops),
            konst("crop_ends", &crop_ends),
            konst("crop_axes", &(2..2 + d as i64).collect::<Vec<_>>()),
        );
        let name = |s: &str| format!("{out}.{s}");
        let mut add = |op: &str, n: &str, inputs: &[&str], attrs| {
            nodes.push(node(op, name(n), inputs, attrs));
            name(n)
        };
        // [1, s_1…s_d·C, Q_1…Q_d] → [1, s_1…s_d, C, Q_1…Q_d] → [1, C, Q_1, s_1, …]
        // → [1, C, Q_1·s_1, …] → the crop.
        let shape = add("Shape", "shape", &[&all], vec![]);
        let batch = add("Slice", "batch", &[&shape, &zero, &one], vec![]);
        let qs = add("Slice", "q", &[&shape, &two, &two_d], vec![]);
        let split = add(
            "Concat",
            "split_shape",
            &[&batch, &mid, &qs],
            vec![attr_int("axis", 0)],
        );
        let blocks = add("Reshape", "blocks", &[&all, &split], vec![]);
        let mut perm = vec![0, 1 + d as i64];
        for j in 0..d as i64 {
            perm.extend([2 + d as i64 + j, 1 + j]);
        }
        let moved = add(
            "Transpose",
            "interleaved",
            &[&blocks],
            vec![attr_ints("perm", &perm)],
        );
        let sq = add("Mul", "sq", &[&qs, &factors], vec![]);
        let joined = add(
            "Concat",
            "joined_shape",
            &[&batch, &channels, &sq],
            vec![attr_int("axis", 0)],
        );
        let full = add("Reshape", "full", &[&moved, &joined], vec![]);
        let mut crop = node(
            "Slice",
            out.to_string(),
            &[&full, &crop_starts, &crop_ends, &crop_axes],
            vec![],
        );
        crop.name = self.node.name.clone();
        nodes.push(crop);
        Some(())
    }

    /// The nodes and initializers that replace the node.
    fn rewrite(&self, layout: Layout) -> (Vec<pb::NodeProto>, Vec<pb::TensorProto>) {
        let (mut nodes, mut inits) = (Vec::new(), Vec::new());
        if layout == Layout::Merged && self.merged(&mut nodes, &mut inits).is_some() {
            return (nodes, inits);
        }
        nodes.clear();
        inits.clear();
        let phase_outputs = self.separate(&mut nodes, &mut inits);
        self.interleave(&phase_outputs, &mut nodes, &mut inits);
        (nodes, inits)
    }

    /// `[1, C, n_1, …, n_d]` per phase → `[1, C, n_1, 1, …, n_d, 1]`, concatenated along
    /// the inserted axes (the last axis first) into `[1, C, n_1, s_1, …, n_d, s_d]`, then
    /// reshaped to the output `[1, C, s_1·n_1, …]`.
    fn interleave(
        &self,
        phases: &[String],
        nodes: &mut Vec<pb::NodeProto>,
        inits: &mut Vec<pb::TensorProto>,
    ) {
        let out = self.out();
        let d = self.strides.len();
        let unsq_axes: Vec<i64> = (0..d).map(|j| 3 + 2 * j as i64).collect();
        let axes_name = format!("{out}.unsqueeze_axes");
        inits.push(i64_init(axes_name.clone(), &unsq_axes));
        let mut level: Vec<String> = phases
            .iter()
            .map(|p| {
                let u = format!("{p}.unsqueezed");
                nodes.push(node("Unsqueeze", u.clone(), &[p, &axes_name], vec![]));
                u
            })
            .collect();
        for j in (0..d).rev() {
            let s = self.strides[j];
            if s == 1 {
                continue;
            }
            level = level
                .chunks(s)
                .enumerate()
                .map(|(g, group)| {
                    let c = format!("{out}.interleave{j}.{g}");
                    let refs: Vec<&str> = group.iter().map(String::as_str).collect();
                    nodes.push(node(
                        "Concat",
                        c.clone(),
                        &refs,
                        vec![attr_int("axis", 3 + 2 * j as i64)],
                    ));
                    c
                })
                .collect();
        }
        // The output shape: a phase's shape times (1, 1, s_1, …, s_d).
        let shape = format!("{out}.phase_shape");
        nodes.push(node("Shape", shape.clone(), &[&phases[0]], vec![]));
        let factors = format!("{out}.stride_factors");
        let mut f = vec![1, 1];
        f.extend(self.strides.iter().map(|&s| s as i64));
        inits.push(i64_init(factors.clone(), &f));
        let target = format!("{out}.shape");
        nodes.push(node("Mul", target.clone(), &[&shape, &factors], vec![]));
        let mut reshape = node("Reshape", out.to_string(), &[&level[0], &target], vec![]);
        reshape.name = self.node.name.clone();
        nodes.push(reshape);
    }
}

/// Rewrites every strided `ConvTranspose` of the graph that can be rewritten exactly
/// (see the module docs) into phase convolutions; returns how many were.
pub(super) fn phase_deconvolutions(proto: &mut pb::ModelProto) -> Result<usize, ModelError> {
    let opset = proto
        .opset_import
        .iter()
        .find(|o| o.domain.is_empty() || o.domain == "ai.onnx")
        .map_or(0, |o| o.version);
    let graph = proto
        .graph
        .as_mut()
        .ok_or_else(|| ModelError::Decode("no graph".into()))?;
    if opset < 13 {
        return Ok(0);
    }
    let mut rewritten = 0;
    let mut nodes = Vec::with_capacity(graph.node.len());
    let mut new_inits = Vec::new();
    for n in std::mem::take(&mut graph.node) {
        if n.op_type == "ConvTranspose"
            && n.domain.is_empty()
            && let Some(deconv) = Deconv::parse(&n, &graph.initializer)
        {
            let layout = if deconv.cout * deconv.phases() <= MERGED_MAX_CHANNELS {
                Layout::Merged
            } else {
                Layout::Separate
            };
            let (ns, is) = deconv.rewrite(layout);
            nodes.extend(ns);
            new_inits.extend(is);
            rewritten += 1;
        } else {
            nodes.push(n);
        }
    }
    graph.node = nodes;
    // The transposed weights no node reads any more.
    let used: std::collections::HashSet<&str> = graph
        .node
        .iter()
        .flat_map(|n| n.input.iter().map(String::as_str))
        .chain(graph.output.iter().map(|o| o.name.as_str()))
        .collect();
    let kept: Vec<pb::TensorProto> = std::mem::take(&mut graph.initializer)
        .into_iter()
        .filter(|t| used.contains(t.name.as_str()))
        .collect();
    graph.initializer = kept;
    graph.initializer.extend(new_inits);
    Ok(rewritten)
}

#[cfg(test)]
mod tests;
