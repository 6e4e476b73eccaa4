//! The paper's network: `y = W2 · tanh(W1 · x + b1) + b2` (tanh hidden layer, linear output).
//! With no hidden units it is a linear readout, `y = W2 · x + b2` (trained in closed form by
//! [`super::ridge`]).
//!
//! Parameters live in one flat vector (W1 row-major, b1, W2 row-major, b2) so the optimiser sees
//! a plain vector. The training loss is the mean over frames of ½‖y − t‖²; its gradient is
//! computed with matrix products (ndarray / matrixmultiply), the batch split across threads.

use ndarray::{Array1, Array2, ArrayView2, Axis, Slice, linalg::general_mat_mul};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

/// tanh as a rational function (the odd 13/6 form Eigen uses for float), clamped at ±7.905
/// where it reaches ±1 in f32: at most 4e-7 from the exact tanh, and unlike libm's tanhf it
/// vectorises. Training and inference both use it, so a model sees one activation.
#[inline]
pub fn tanh(x: f32) -> f32 {
    const A: [f32; 7] = [
        4.893_524_6e-3,
        6.372_619_3e-4,
        1.485_722_4e-5,
        5.122_297e-8,
        -8.604_672e-11,
        2.000_188e-13,
        -2.760_768_5e-16,
    ];
    const B: [f32; 4] = [4.893_525e-3, 2.268_434_6e-3, 1.185_347_1e-4, 1.198_258_4e-6];
    let x = x.clamp(-7.905_311, 7.905_311);
    let x2 = x * x;
    let p = ((((((A[6] * x2 + A[5]) * x2 + A[4]) * x2 + A[3]) * x2 + A[2]) * x2 + A[1]) * x2
        + A[0])
        * x;
    let q = ((B[3] * x2 + B[2]) * x2 + B[1]) * x2 + B[0];
    p / q
}

/// Layer sizes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Shape {
    /// Inputs.
    pub inputs: usize,
    /// Hidden tanh units (0: a linear readout).
    pub hidden: usize,
    /// Linear outputs.
    pub outputs: usize,
}

impl Shape {
    /// Length of the flat parameter vector.
    pub fn params(&self) -> usize {
        self.hidden * self.inputs
            + self.hidden
            + self.outputs * self.readout_inputs()
            + self.outputs
    }

    /// [`Shape::params`] with checked arithmetic: `None` when the count overflows (a shape read
    /// from a file is checked with this before anything is allocated).
    pub fn checked_params(&self) -> Option<usize> {
        let first = self
            .hidden
            .checked_mul(self.inputs)?
            .checked_add(self.hidden)?;
        let readout = self
            .outputs
            .checked_mul(self.readout_inputs())?
            .checked_add(self.outputs)?;
        first.checked_add(readout)
    }

    /// Inputs of the output layer: the hidden units, or the inputs themselves.
    pub fn readout_inputs(&self) -> usize {
        if self.hidden == 0 {
            self.inputs
        } else {
            self.hidden
        }
    }
}

/// A network ready for inference.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    shape: Shape,
    w1: Array2<f32>,
    b1: Array1<f32>,
    w2: Array2<f32>,
    b2: Array1<f32>,
}

impl Mlp {
    /// Builds the network from a flat parameter vector of length `shape.params()`.
    pub fn from_params(shape: Shape, w: &[f64]) -> Option<Self> {
        if w.len() != shape.params() {
            return None;
        }
        let (h, i, o) = (shape.hidden, shape.inputs, shape.outputs);
        let r = shape.readout_inputs();
        let f = |r: &[f64]| r.iter().map(|&v| v as f32).collect::<Vec<f32>>();
        let (a, rest) = w.split_at(h * i);
        let (b, rest) = rest.split_at(h);
        let (c, d) = rest.split_at(o * r);
        Some(Self {
            shape,
            w1: Array2::from_shape_vec((h, i), f(a)).ok()?,
            b1: Array1::from(f(b)),
            w2: Array2::from_shape_vec((o, r), f(c)).ok()?,
            b2: Array1::from(f(d)),
        })
    }

    /// The flat parameter vector.
    pub fn params(&self) -> Vec<f64> {
        self.w1
            .iter()
            .chain(&self.b1)
            .chain(&self.w2)
            .chain(&self.b2)
            .map(|&v| f64::from(v))
            .collect()
    }

    /// Layer sizes.
    pub fn shape(&self) -> Shape {
        self.shape
    }

    /// Seeded initialisation: uniform in ±1/√fan-in (deterministic for a seed on every platform).
    pub fn init_params(shape: Shape, seed: u64) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut uniform =
            |scale: f64| ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * scale;
        let s1 = 1.0 / (shape.inputs as f64).sqrt();
        let s2 = 1.0 / (shape.readout_inputs() as f64).sqrt();
        let mut w = Vec::with_capacity(shape.params());
        w.extend((0..shape.hidden * shape.inputs).map(|_| uniform(s1)));
        w.extend((0..shape.hidden).map(|_| uniform(s1)));
        w.extend((0..shape.outputs * shape.readout_inputs()).map(|_| uniform(s2)));
        w.extend((0..shape.outputs).map(|_| uniform(s2)));
        w
    }

    /// Outputs for a batch of inputs (rows).
    pub fn forward(&self, x: ArrayView2<'_, f32>) -> Array2<f32> {
        if self.shape.hidden == 0 {
            let mut y = x.dot(&self.w2.t());
            y += &self.b2;
            return y;
        }
        let mut h = x.dot(&self.w1.t());
        h += &self.b1;
        h.mapv_inplace(tanh);
        let mut y = h.dot(&self.w2.t());
        y += &self.b2;
        y
    }

    /// Outputs for one input, into `out` (no allocation: for a streaming loop).
    pub fn forward_one(&self, x: &[f32], hidden: &mut [f32], out: &mut [f32]) {
        for ((h, row), b) in hidden.iter_mut().zip(self.w1.rows()).zip(&self.b1) {
            let a: f32 = row.iter().zip(x).map(|(w, v)| w * v).sum();
            *h = tanh(a + b);
        }
        let readout: &[f32] = if self.shape.hidden == 0 { x } else { hidden };
        for ((o, row), b) in out.iter_mut().zip(self.w2.rows()).zip(&self.b2) {
            *o = row.iter().zip(readout).map(|(w, v)| w * v).sum::<f32>() + b;
        }
    }
}

/// Mean-over-frames ½‖y − t‖² and its gradient, on data held once, split across threads, each
/// with buffers allocated once (the optimiser calls this thousands of times).
pub struct Loss<'a> {
    shape: Shape,
    x: ArrayView2<'a, f32>,
    t: ArrayView2<'a, f32>,
    parts: Vec<Workspace>,
}

/// One thread's rows and buffers.
struct Workspace {
    rows: std::ops::Range<usize>,
    h: Array2<f32>,
    dy: Array2<f32>,
    dh: Array2<f32>,
    dw1: Array2<f32>,
    dw2: Array2<f32>,
    db1: Vec<f32>,
    value: f64,
}

impl<'a> Loss<'a> {
    /// The loss of inputs `x` (rows) against targets `t`.
    pub fn new(
        shape: Shape,
        x: ArrayView2<'a, f32>,
        t: ArrayView2<'a, f32>,
        threads: usize,
    ) -> Self {
        let n = x.nrows();
        let chunk = n.div_ceil(threads.max(1)).max(1);
        let parts = (0..n)
            .step_by(chunk)
            .map(|lo| {
                let rows = lo..(lo + chunk).min(n);
                let m = rows.len();
                Workspace {
                    rows,
                    h: Array2::zeros((m, shape.hidden)),
                    dy: Array2::zeros((m, shape.outputs)),
                    dh: Array2::zeros((m, shape.hidden)),
                    dw1: Array2::zeros((shape.hidden, shape.inputs)),
                    dw2: Array2::zeros((shape.outputs, shape.hidden)),
                    db1: vec![0.0; shape.hidden],
                    value: 0.0,
                }
            })
            .collect();
        Self { shape, x, t, parts }
    }

    /// Loss and gradient at `w` (flat parameters).
    pub fn evaluate(&mut self, w: &[f64], grad: &mut [f64]) -> f64 {
        let Some(net) = Mlp::from_params(self.shape, w) else {
            grad.fill(f64::NAN);
            return f64::NAN;
        };
        let (x, t, net) = (self.x, self.t, &net);
        std::thread::scope(|scope| {
            for ws in &mut self.parts {
                scope.spawn(move || ws.run(net, x, t));
            }
        });
        grad.fill(0.0);
        let mut value = 0.0;
        let (h, i, o) = (self.shape.hidden, self.shape.inputs, self.shape.outputs);
        for ws in &self.parts {
            value += ws.value;
            let (g1, rest) = grad.split_at_mut(h * i);
            let (gb1, rest) = rest.split_at_mut(h);
            let (g2, gb2) = rest.split_at_mut(o * h);
            add(g1, ws.dw1.iter());
            add(gb1, ws.db1.iter());
            add(g2, ws.dw2.iter());
            add(gb2, ws.dy.sum_axis(Axis(0)).iter());
        }
        let scale = 1.0 / self.x.nrows().max(1) as f64;
        grad.iter_mut().for_each(|g| *g *= scale);
        value * scale
    }
}

fn add<'b>(acc: &mut [f64], v: impl Iterator<Item = &'b f32>) {
    for (a, b) in acc.iter_mut().zip(v) {
        *a += f64::from(*b);
    }
}

impl Workspace {
    /// Σ ½‖y − t‖² over this part's rows and the (undivided) gradient pieces.
    fn run(&mut self, net: &Mlp, x: ArrayView2<'_, f32>, t: ArrayView2<'_, f32>) {
        let rows = Slice::from(self.rows.clone());
        let (x, t) = (x.slice_axis(Axis(0), rows), t.slice_axis(Axis(0), rows));
        general_mat_mul(1.0, &x, &net.w1.t(), 0.0, &mut self.h);
        // One pass for bias and activation (the arrays are large; each pass is memory-bound).
        let (hidden, b1) = (self.h.ncols(), net.b1.as_slice().unwrap_or_default());
        if let Some(h) = self.h.as_slice_mut() {
            for row in h.chunks_exact_mut(hidden) {
                for (v, b) in row.iter_mut().zip(b1) {
                    *v = tanh(*v + b);
                }
            }
        }
        general_mat_mul(1.0, &self.h, &net.w2.t(), 0.0, &mut self.dy);
        self.dy += &net.b2;
        self.dy -= &t;
        self.value = self
            .dy
            .iter()
            .map(|&e| 0.5 * f64::from(e) * f64::from(e))
            .sum();
        general_mat_mul(1.0, &self.dy.t(), &self.h, 0.0, &mut self.dw2);
        general_mat_mul(1.0, &self.dy, &net.w2, 0.0, &mut self.dh);
        // tanh' = 1 − h², and the bias gradient (column sums) in the same pass.
        self.db1.fill(0.0);
        if let (Some(dh), Some(h)) = (self.dh.as_slice_mut(), self.h.as_slice()) {
            for (d, h) in dh.chunks_exact_mut(hidden).zip(h.chunks_exact(hidden)) {
                for ((dv, hv), acc) in d.iter_mut().zip(h).zip(&mut self.db1) {
                    *dv *= 1.0 - hv * hv;
                    *acc += *dv;
                }
            }
        }
        general_mat_mul(1.0, &self.dh.t(), &x, 0.0, &mut self.dw1);
    }
}

impl super::scg::Objective for Loss<'_> {
    fn dim(&self) -> usize {
        self.shape.params()
    }
    fn value_and_gradient(&mut self, w: &[f64], grad: &mut [f64]) -> f64 {
        self.evaluate(w, grad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(n: usize, shape: Shape) -> (Array2<f32>, Array2<f32>) {
        let x = Array2::from_shape_fn((n, shape.inputs), |(r, c)| {
            ((r * 7 + c * 3) as f32 * 0.37).sin()
        });
        let t = Array2::from_shape_fn((n, shape.outputs), |(r, c)| ((r + c) as f32 * 0.21).cos());
        (x, t)
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let shape = Shape {
            inputs: 5,
            hidden: 4,
            outputs: 3,
        };
        let (x, t) = data(23, shape);
        let mut loss = Loss::new(shape, x.view(), t.view(), 2);
        let w = Mlp::init_params(shape, 7);
        let mut g = vec![0.0; shape.params()];
        loss.evaluate(&w, &mut g);
        let mut scratch = vec![0.0; shape.params()];
        for k in 0..shape.params() {
            let h = 1e-3;
            let (mut plus, mut minus) = (w.clone(), w.clone());
            plus[k] += h;
            minus[k] -= h;
            let numeric = (loss.evaluate(&plus, &mut scratch)
                - loss.evaluate(&minus, &mut scratch))
                / (2.0 * h);
            assert!(
                (numeric - g[k]).abs() < 2e-4 * (1.0 + numeric.abs()),
                "param {k}: {numeric} vs {}",
                g[k]
            );
        }
    }

    #[test]
    fn thread_count_does_not_change_the_result_beyond_rounding() {
        let shape = Shape {
            inputs: 6,
            hidden: 8,
            outputs: 3,
        };
        let (x, t) = data(101, shape);
        let w = Mlp::init_params(shape, 3);
        let (mut g1, mut g3) = (vec![0.0; shape.params()], vec![0.0; shape.params()]);
        let v1 = Loss::new(shape, x.view(), t.view(), 1).evaluate(&w, &mut g1);
        let v3 = Loss::new(shape, x.view(), t.view(), 3).evaluate(&w, &mut g3);
        assert!((v1 - v3).abs() < 1e-6);
        assert!(g1.iter().zip(&g3).all(|(a, b)| (a - b).abs() < 1e-5));
    }

    #[test]
    fn tanh_is_within_4e7_of_the_exact_function() {
        for i in -20_000..=20_000 {
            let x = i as f32 * 5e-4;
            assert!((tanh(x) - x.tanh()).abs() < 4e-7, "{x}");
        }
        assert_eq!(tanh(50.0), 1.0);
        assert_eq!(tanh(-1e30), -1.0);
        assert_eq!(tanh(0.0), 0.0);
    }

    #[test]
    fn single_frame_forward_equals_batch_forward() {
        let shape = Shape {
            inputs: 42,
            hidden: 80,
            outputs: 3,
        };
        let net = Mlp::from_params(shape, &Mlp::init_params(shape, 1)).expect("params");
        let (x, _) = data(4, shape);
        let batch = net.forward(x.view());
        let (mut h, mut y) = (vec![0.0; 80], vec![0.0; 3]);
        for r in 0..4 {
            net.forward_one(x.row(r).as_slice().expect("contiguous"), &mut h, &mut y);
            for c in 0..3 {
                assert!((y[c] - batch[[r, c]]).abs() < 1e-4);
            }
        }
        assert_eq!(Mlp::from_params(shape, &net.params()), Some(net));
    }
}
