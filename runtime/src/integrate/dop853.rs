//! Dormand–Prince 8(5,3), following Hairer's `dop853.f` (Hairer, Nørsett & Wanner, *Solving
//! Ordinary Differential Equations I*, 2nd ed., §II.10): the 12-stage explicit Runge–Kutta method
//! of order 8, FSAL, with
//!
//! - the combined error estimate of `dop853.f`: with `err5`, `err3` the (squared, scaled) norms of
//!   the 5th- and 3rd-order embedded differences,
//!   `err = |h| · err5 / sqrt(n · (err5 + 0.01 · err3))`, which behaves like an 8th-order
//!   estimate for small `h` and stays reliable for large `h`;
//! - the step size controller `h_new = h / clamp(err^(1/8 − 0.2·β) / err_old^β / safety)`;
//! - the initial step heuristic `HINIT` with order 8;
//! - the 7th-order continuous extension `CONTD8`, which needs three more stages (14–16) per
//!   accepted step; they are evaluated only for accepted steps.
//!
//! Counting: 1 evaluation at the start, 1 in `HINIT` (without `h0`), 11 per attempted step
//! (stages 2–12; stage 1 is the previous step's last), and 4 per accepted step (stage 13 =
//! `f(t_new, x_new)`, the next step's first, plus stages 14–16), plus 1 after each projection.
//!
//! Step size control reads `safety`, `fac_min`, `fac_max` and `beta` from [`IntegratorOptions`] as
//! given. Its defaults are `dopri5.f`'s (0.9, 0.2, 10, 0.04), which work well here too;
//! `dop853.f`'s own defaults (0.9, 0.333, 6, 0) are [`hairer_step_control`].
//!
//! The method is data ([`TABLEAU`]) of the driver in [`super::runge_kutta`]: the error estimate is
//! its [`ErrorEstimate::Combined`], the continuous extension its [`DenseForm::Contd8`] with the
//! stages 14–16 as dense-output stages. Generic over the state dimension `X`; all stage vectors
//! live in the [`Dop853`] workspace, so
//! [`Integrator::integrate`](super::Integrator::integrate) does not allocate for fixed sizes.
//! Forward in time only.

// The coefficients are kept with all the digits `dop853.f` publishes, so that they can be compared
// with the source digit by digit; f64 rounds them.
#![allow(clippy::excessive_precision)]

use super::options::IntegratorOptions;
use super::runge_kutta::{ExplicitMethod, RungeKutta};
use super::tableau::{DenseForm, DenseTableau, ErrorEstimate, Tableau};

/// `options` with `dop853.f`'s default step size control: safety 0.9, `h_new/h ∈ [0.333, 6]`,
/// no PI term (β = 0).
pub fn hairer_step_control(options: IntegratorOptions) -> IntegratorOptions {
    IntegratorOptions { safety: 0.9, fac_min: 0.333, fac_max: 6.0, beta: 0.0, ..options }
}

// ---------------------------------------------------------------------------------------------
// Coefficients (dop853.f). Stages are numbered 1..16 as in the code; in the tables below a stage
// is referred to by its 0-based index into the workspace's `k` (stage s ↔ k[s − 1]). Each row
// lists only the non-zero entries as (index, coefficient).
// ---------------------------------------------------------------------------------------------

const C2: f64 = 0.526001519587677318785587544488e-01;
const C3: f64 = 0.789002279381515978178381316732e-01;
const C4: f64 = 0.118350341907227396726757197510e+00;
const C5: f64 = 0.281649658092772603273242802490e+00;
const C6: f64 = 0.333333333333333333333333333333e+00;
const C7: f64 = 0.25e+00;
const C8: f64 = 0.307692307692307692307692307692e+00;
const C9: f64 = 0.651282051282051282051282051282e+00;
const C10: f64 = 0.6e+00;
const C11: f64 = 0.857142857142857142857142857142e+00;
// C12 = C13 = 1.
const C14: f64 = 0.1e+00;
const C15: f64 = 0.2e+00;
const C16: f64 = 0.777777777777777777777777777778e+00;

/// Stages 2..=12: `(c_s, a_s·)`.
const STAGES: [(f64, &[(usize, f64)]); 11] = [
    (C2, &[(0, 5.26001519587677318785587544488e-2)]),
    (C3, &[(0, 1.97250569845378994544595329183e-2), (1, 5.91751709536136983633785987549e-2)]),
    (C4, &[(0, 2.95875854768068491816892993775e-2), (2, 8.87627564304205475450678981324e-2)]),
    (
        C5,
        &[
            (0, 2.41365134159266685502369798665e-1),
            (2, -8.84549479328286085344864962717e-1),
            (3, 9.24834003261792003115737966543e-1),
        ],
    ),
    (
        C6,
        &[
            (0, 3.7037037037037037037037037037e-2),
            (3, 1.70828608729473871279604482173e-1),
            (4, 1.25467687566822425016691814123e-1),
        ],
    ),
    (
        C7,
        &[
            (0, 3.7109375e-2),
            (3, 1.70252211019544039314978060272e-1),
            (4, 6.02165389804559606850219397283e-2),
            (5, -1.7578125e-2),
        ],
    ),
    (
        C8,
        &[
            (0, 3.70920001185047927108779319836e-2),
            (3, 1.70383925712239993810214054705e-1),
            (4, 1.07262030446373284651809199168e-1),
            (5, -1.53194377486244017527936158236e-2),
            (6, 8.27378916381402288758473766002e-3),
        ],
    ),
    (
        C9,
        &[
            (0, 6.24110958716075717114429577812e-1),
            (3, -3.36089262944694129406857109825e0),
            (4, -8.68219346841726006818189891453e-1),
            (5, 2.75920996994467083049415600797e1),
            (6, 2.01540675504778934086186788979e1),
            (7, -4.34898841810699588477366255144e1),
        ],
    ),
    (
        C10,
        &[
            (0, 4.77662536438264365890433908527e-1),
            (3, -2.48811461997166764192642586468e0),
            (4, -5.90290826836842996371446475743e-1),
            (5, 2.12300514481811942347288949897e1),
            (6, 1.52792336328824235832596922938e1),
            (7, -3.32882109689848629194453265587e1),
            (8, -2.03312017085086261358222928593e-2),
        ],
    ),
    (
        C11,
        &[
            (0, -9.3714243008598732571704021658e-1),
            (3, 5.18637242884406370830023853209e0),
            (4, 1.09143734899672957818500254654e0),
            (5, -8.14978701074692612513997267357e0),
            (6, -1.85200656599969598641566180701e1),
            (7, 2.27394870993505042818970056734e1),
            (8, 2.49360555267965238987089396762e0),
            (9, -3.0467644718982195003823669022e0),
        ],
    ),
    (
        1.0,
        &[
            (0, 2.27331014751653820792359768449e0),
            (3, -1.05344954667372501984066689879e1),
            (4, -2.00087205822486249909675718444e0),
            (5, -1.79589318631187989172765950534e1),
            (6, 2.79488845294199600508499808837e1),
            (7, -2.85899827713502369474065508674e0),
            (8, -8.87285693353062954433549289258e0),
            (9, 1.23605671757943030647266201528e1),
            (10, 6.43392746015763530355970484046e-1),
        ],
    ),
];

/// Weights of the 8th-order solution (`b_2..b_5 = 0`).
const B: [(usize, f64); 8] = [
    (0, 5.42937341165687622380535766363e-2),
    (5, 4.45031289275240888144113950566e0),
    (6, 1.89151789931450038304281599044e0),
    (7, -5.8012039600105847814672114227e0),
    (8, 3.1116436695781989440891606237e-1),
    (9, -1.52160949662516078556178806805e-1),
    (10, 2.01365400804030348374776537501e-1),
    (11, 4.47106157277725905176885569043e-2),
];

/// Weights of the embedded 3rd-order solution (stages 1, 9, 12).
const BHH: [(usize, f64); 3] = [
    (0, 0.244094488188976377952755905512e+00),
    (8, 0.733846688281611857341361741547e+00),
    (11, 0.220588235294117647058823529412e-01),
];

/// `b − b̂`, the 8th- minus the embedded 5th-order weights.
const ER: [(usize, f64); 8] = [
    (0, 0.1312004499419488073250102996e-01),
    (5, -0.1225156446376204440720569753e+01),
    (6, -0.4957589496572501915214079952e+00),
    (7, 0.1664377182454986536961530415e+01),
    (8, -0.3503288487499736816886487290e+00),
    (9, 0.3341791187130174790297318841e+00),
    (10, 0.8192320648511571246570742613e-01),
    (11, -0.2235530786388629525884427845e-01),
];

/// The dense-output stages 14..=16: `(c_s, a_s·)`; index 12 is stage 13, `f(t + h, x_new)`.
const DENSE_STAGES: [(f64, &[(usize, f64)]); 3] = [
    (
        C14,
        &[
            (0, 5.61675022830479523392909219681e-2),
            (6, 2.53500210216624811088794765333e-1),
            (7, -2.46239037470802489917441475441e-1),
            (8, -1.24191423263816360469010140626e-1),
            (9, 1.5329179827876569731206322685e-1),
            (10, 8.20105229563468988491666602057e-3),
            (11, 7.56789766054569976138603589584e-3),
            (12, -8.298e-3),
        ],
    ),
    (
        C15,
        &[
            (0, 3.18346481635021405060768473261e-2),
            (5, 2.83009096723667755288322961402e-2),
            (6, 5.35419883074385676223797384372e-2),
            (7, -5.49237485713909884646569340306e-2),
            (10, -1.08347328697249322858509316994e-4),
            (11, 3.82571090835658412954920192323e-4),
            (12, -3.40465008687404560802977114492e-4),
            (13, 1.41312443674632500278074618366e-1),
        ],
    ),
    (
        C16,
        &[
            (0, -4.28896301583791923408573538692e-1),
            (5, -4.69762141536116384314449447206e0),
            (6, 7.68342119606259904184240953878e0),
            (7, 4.06898981839711007970213554331e0),
            (8, 3.56727187455281109270669543021e-1),
            (12, -1.39902416515901462129418009734e-3),
            (13, 2.9475147891527723389556272149e0),
            (14, -9.15095847217987001081870187138e0),
        ],
    ),
];

/// The stages the dense-output coefficients `d4·..d7·` combine: 1, 6..=16.
const D_STAGES: [usize; 12] = [0, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15];

/// `d4·, d5·, d6·, d7·` of `dop853.f`, over [`D_STAGES`].
const D: [[f64; 12]; 4] = [
    [
        -0.84289382761090128651353491142e+01,
        0.56671495351937776962531783590e+00,
        -0.30689499459498916912797304727e+01,
        0.23846676565120698287728149680e+01,
        0.21170345824450282767155149946e+01,
        -0.87139158377797299206789907490e+00,
        0.22404374302607882758541771650e+01,
        0.63157877876946881815570249290e+00,
        -0.88990336451333310820698117400e-01,
        0.18148505520854727256656404962e+02,
        -0.91946323924783554000451984436e+01,
        -0.44360363875948939664310572000e+01,
    ],
    [
        0.10427508642579134603413151009e+02,
        0.24228349177525818288430175319e+03,
        0.16520045171727028198505394887e+03,
        -0.37454675472269020279518312152e+03,
        -0.22113666853125306036270938578e+02,
        0.77334326684722638389603898808e+01,
        -0.30674084731089398182061213626e+02,
        -0.93321305264302278729567221706e+01,
        0.15697238121770843886131091075e+02,
        -0.31139403219565177677282850411e+02,
        -0.93529243588444783865713862664e+01,
        0.35816841486394083752465898540e+02,
    ],
    [
        0.19985053242002433820987653617e+02,
        -0.38703730874935176555105901742e+03,
        -0.18917813819516756882830838328e+03,
        0.52780815920542364900561016686e+03,
        -0.11573902539959630126141871134e+02,
        0.68812326946963000169666922661e+01,
        -0.10006050966910838403183860980e+01,
        0.77771377980534432092869265740e+00,
        -0.27782057523535084065932004339e+01,
        -0.60196695231264120758267380846e+02,
        0.84320405506677161018159903784e+02,
        0.11992291136182789328035130030e+02,
    ],
    [
        -0.25693933462703749003312586129e+02,
        -0.15418974869023643374053993627e+03,
        -0.23152937917604549567536039109e+03,
        0.35763911791061412378285349910e+03,
        0.93405324183624310003907691704e+02,
        -0.37458323136451633156875139351e+02,
        0.10409964950896230045147246184e+03,
        0.29840293426660503123344363579e+02,
        -0.43533456590011143754432175058e+02,
        0.96324553959188282948394950600e+02,
        -0.39177261675615439165231486172e+02,
        -0.14972683625798562581422125276e+03,
    ],
];

/// [`D`] as sparse rows over [`D_STAGES`].
const fn d_row(m: usize) -> [(usize, f64); 12] {
    let mut row = [(0, 0.0); 12];
    let mut j = 0;
    while j < 12 {
        row[j] = (D_STAGES[j], D[m][j]);
        j += 1;
    }
    row
}
const D4: [(usize, f64); 12] = d_row(0);
const D5: [(usize, f64); 12] = d_row(1);
const D6: [(usize, f64); 12] = d_row(2);
const D7: [(usize, f64); 12] = d_row(3);

/// Dormand–Prince 8(5,3) (`dop853.f`).
pub const TABLEAU: Tableau = Tableau {
    order: 8,
    stages: &STAGES,
    prescale_single_terms: false,
    b: &B,
    error: ErrorEstimate::Combined { er: &ER, bhh: &BHH },
    // dop853.f: EXPO1 = 1/8 − 0.2·β.
    expo: (1.0 / 8.0, 0.2),
    dense: DenseTableau {
        form: DenseForm::Contd8,
        stages: &DENSE_STAGES,
        rows: &[&D4, &D5, &D6, &D7],
    },
};

/// The method of [`Dop853`].
#[derive(Clone, Copy, Debug)]
pub struct Dop853Method;

impl ExplicitMethod for Dop853Method {
    const TABLEAU: &'static Tableau = &TABLEAU;
}

/// Workspace of the Dormand–Prince 8(5,3) integrator.
pub type Dop853<X> = RungeKutta<X, Dop853Method>;

#[cfg(test)]
mod tests {
    //! The typed coefficients, checked against the conditions they must satisfy.

    use super::*;

    /// The full 16×16 matrix A and nodes c (stage 1 at index 0; stage 13 at c = 1 with the
    /// weights b as its row, since x_new = x + h Σ b_j k_j).
    fn tableau() -> ([[f64; 16]; 16], [f64; 16]) {
        let mut a = [[0.0; 16]; 16];
        let mut c = [0.0; 16];
        for (s, &(cs, row)) in STAGES.iter().enumerate() {
            c[s + 1] = cs;
            for &(j, v) in row {
                a[s + 1][j] = v;
            }
        }
        c[12] = 1.0;
        for &(j, v) in &B {
            a[12][j] = v;
        }
        for (s, &(cs, row)) in DENSE_STAGES.iter().enumerate() {
            c[13 + s] = cs;
            for &(j, v) in row {
                a[13 + s][j] = v;
            }
        }
        (a, c)
    }

    #[test]
    fn rows_sum_to_nodes() {
        // Summed without cancellation error (Neumaier), so that what is checked is the rounded
        // coefficients, not the summation (a plain sum of row 9 is off by 6e-15 from round-off
        // alone). The published 30-digit values satisfy Σ a = c to ~1e-29, but rounding each to
        // f64 moves it by up to ε/2 relative: row 10 (Σ|a| ≈ 73) comes out 1.8e-15 off. So the
        // bound is 1e-15 plus that rounding, which still catches any wrong digit before the 15th.
        fn exact_sum(v: &[f64]) -> f64 {
            let (mut sum, mut comp) = (0.0f64, 0.0f64);
            for &x in v {
                let t = sum + x;
                comp += if sum.abs() >= x.abs() { (sum - t) + x } else { (x - t) + sum };
                sum = t;
            }
            sum + comp
        }
        let (a, c) = tableau();
        let (mut worst, mut worst_plain): (f64, f64) = (0.0, 0.0);
        for s in 0..16 {
            let sum = exact_sum(&a[s]);
            let rounding = a[s].iter().map(|v| v.abs()).sum::<f64>() * f64::EPSILON / 2.0;
            assert!(
                (sum - c[s]).abs() <= 1e-15 + rounding,
                "stage {}: Σ a = {sum}, c = {}",
                s + 1,
                c[s]
            );
            worst = worst.max((sum - c[s]).abs());
            worst_plain = worst_plain.max((a[s].iter().sum::<f64>() - c[s]).abs());
            // Explicit: only earlier stages.
            assert!(a[s][s..].iter().all(|&v| v == 0.0), "stage {} is not explicit", s + 1);
        }
        eprintln!(
            "row sums: largest |Σ_j a_ij − c_i| = {worst:e} (plain f64 sum: {worst_plain:e})"
        );
    }

    /// Rooted trees as lists of subtrees, all of them up to `max_order` (each once).
    #[derive(Clone, Debug)]
    struct Tree {
        order: usize,
        gamma: f64,
        children: Vec<usize>,
    }

    fn trees(max_order: usize) -> Vec<Tree> {
        // A tree is a root with a multiset of subtrees; multisets as non-decreasing index lists
        // into the trees built so far (of smaller order), with orders summing to order − 1.
        fn extend(
            all: &[Tree],
            need: usize,
            min_idx: usize,
            cur: &mut Vec<usize>,
            out: &mut Vec<Vec<usize>>,
        ) {
            if need == 0 {
                out.push(cur.clone());
                return;
            }
            for idx in min_idx..all.len() {
                if all[idx].order <= need {
                    cur.push(idx);
                    extend(all, need - all[idx].order, idx, cur, out);
                    cur.pop();
                }
            }
        }
        let mut all = vec![Tree { order: 1, gamma: 1.0, children: vec![] }];
        for order in 2..=max_order {
            let mut lists = Vec::new();
            extend(&all, order - 1, 0, &mut Vec::new(), &mut lists);
            for children in lists {
                let gamma = order as f64 * children.iter().map(|&c| all[c].gamma).product::<f64>();
                all.push(Tree { order, gamma, children });
            }
        }
        all
    }

    /// Φ_i(τ) for every tree: Π over children of (A Φ(child))_i, restricted to the first `s` stages.
    fn stage_weights(all: &[Tree], a: &[[f64; 16]; 16], s: usize) -> Vec<Vec<f64>> {
        let mut phi: Vec<Vec<f64>> = Vec::new();
        for t in all {
            let mut v = vec![1.0; s];
            for &c in &t.children {
                for i in 0..s {
                    v[i] *= (0..s).map(|j| a[i][j] * phi[c][j]).sum::<f64>();
                }
            }
            phi.push(v);
        }
        phi
    }

    /// Checks `Σ_i w_i Φ_i(τ) = 1/γ(τ)` for all trees up to `order`; returns the number of trees.
    fn check_order(weights: &[f64; 16], s: usize, order: usize, tol: f64, what: &str) -> usize {
        let (a, _) = tableau();
        let all = trees(order);
        let phi = stage_weights(&all, &a, s);
        let mut worst: f64 = 0.0;
        for (t, p) in all.iter().zip(&phi) {
            let value: f64 = (0..s).map(|i| weights[i] * p[i]).sum();
            let off = value - 1.0 / t.gamma;
            assert!(
                off.abs() < tol,
                "{what}: order condition of a tree of order {} off by {off:e}",
                t.order
            );
            worst = worst.max(off.abs());
        }
        eprintln!(
            "{what}: {} order conditions up to order {order}, worst residual {worst:e}",
            all.len()
        );
        all.len()
    }

    fn dense(row: &[(usize, f64)]) -> [f64; 16] {
        let mut w = [0.0; 16];
        for &(j, v) in row {
            w[j] = v;
        }
        w
    }

    #[test]
    fn trees_are_counted_right() {
        // Number of rooted trees of orders 1..=8: 1, 1, 2, 4, 9, 20, 48, 115.
        let all = trees(8);
        let counts: Vec<usize> =
            (1..=8).map(|q| all.iter().filter(|t| t.order == q).count()).collect();
        assert_eq!(counts, [1, 1, 2, 4, 9, 20, 48, 115]);
    }

    #[test]
    fn eighth_order_conditions() {
        let n = check_order(&dense(&B), 12, 8, 2e-13, "b");
        assert_eq!(n, 200);
    }

    #[test]
    fn embedded_fifth_and_third_order_conditions() {
        let b = dense(&B);
        let er = dense(&ER);
        let mut b5 = [0.0; 16];
        for j in 0..16 {
            b5[j] = b[j] - er[j];
        }
        check_order(&b5, 12, 5, 1e-13, "b − er (5th order)");
        check_order(&dense(&BHH), 12, 3, 1e-13, "bhh (3rd order)");
        // Neither estimate is of higher order (it would estimate nothing): some 6th- resp.
        // 4th-order condition fails.
        let (a, _) = tableau();
        for (w, q) in [(b5, 6), (dense(&BHH), 4)] {
            let all = trees(q);
            let phi = stage_weights(&all, &a, 12);
            let worst = all
                .iter()
                .zip(&phi)
                .map(|(t, p)| ((0..12).map(|i| w[i] * p[i]).sum::<f64>() - 1.0 / t.gamma).abs())
                .fold(0.0, f64::max);
            assert!(worst > 1e-6, "order {q} conditions hold too");
        }
    }

    /// The dense output as weights b_j(θ) on the 16 stages:
    /// x(t + θh) = x + h Σ_j b_j(θ) k_j, from the CONT formulas with
    /// x_new − x = h Σ b k and k13 = f(t + h, x_new).
    fn dense_weights(theta: f64) -> [f64; 16] {
        let b = dense(&B);
        let s = theta;
        let s1 = 1.0 - s;
        let mut w = [0.0; 16];
        for j in 0..16 {
            let ydiff = b[j];
            let k1 = if j == 0 { 1.0 } else { 0.0 };
            let k13 = if j == 12 { 1.0 } else { 0.0 };
            let bspl = k1 - ydiff;
            let r3 = ydiff - k13 - bspl;
            let d = |m: usize| D_STAGES.iter().position(|&i| i == j).map_or(0.0, |p| D[m][p]);
            let conpar = d(0) + s * (d(1) + s1 * (d(2) + s * d(3)));
            w[j] = s * (ydiff + s1 * (bspl + s * (r3 + s1 * conpar)));
        }
        w
    }

    #[test]
    fn dense_output_has_order_seven() {
        // The continuous extension satisfies the order conditions with 1/γ replaced by θ^q/γ
        // for all trees up to order 7, for every θ (and, inside the step, not those of order 8).
        let (a, _) = tableau();
        let all = trees(8);
        let phi = stage_weights(&all, &a, 16);
        for &theta in &[0.1, 0.25, 0.5, 0.7, 0.9, 1.0] {
            let w = dense_weights(theta);
            let (mut worst7, mut worst8): (f64, f64) = (0.0, 0.0);
            for (t, p) in all.iter().zip(&phi) {
                let value: f64 = (0..16).map(|i| w[i] * p[i]).sum();
                let off = value - theta.powi(t.order as i32) / t.gamma;
                if t.order <= 7 {
                    assert!(
                        off.abs() < 1e-12,
                        "θ = {theta}: tree of order {} off by {off:e}",
                        t.order
                    );
                    worst7 = worst7.max(off.abs());
                } else {
                    worst8 = worst8.max(off.abs());
                }
            }
            eprintln!("dense output θ = {theta}: worst residual up to order 7 {worst7:e}, of order 8 {worst8:e}");
            if theta == 1.0 {
                // At θ = 1 it is the 8th-order solution itself.
                assert!(worst8 < 1e-12);
            } else {
                assert!(worst8 > 1e-8, "θ = {theta}: order 8 inside the step?");
            }
        }
    }
}
