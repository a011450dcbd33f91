//! A synthetic QP with the structure of one SQP step of the path-following MPC, for tests and
//! benches (the real one is built by `fastslow-mpc`).
//!
//! Condensation-free (states kept as variables, so the matrices are banded). For stages
//! $k = 0..N$: states $x_k \in \mathbb R^6$ (position $p_x, p_y$, heading $\theta$, speed $v$,
//! turn rate $\omega$, path progress $s$), inputs $u_k \in \mathbb R^3$ for $k < N$ (speed and
//! turn-rate commands, progress rate), and one contouring slack $\sigma_k \ge 0$ for $k \ge 1$.
//! Variables are ordered stage by stage: $x_0, u_0, x_1, \sigma_1, u_1, \dots, x_N, \sigma_N$.
//!
//! - Cost: $\sum_{k\ge1} (x_k - r_k)^T Q (x_k - r_k) + \sum_k u_k^T R u_k + \sum_k
//!   (\rho \sigma_k + \epsilon \sigma_k^2)$, with $Q$ coupling $p_x, p_y$; the constant is
//!   dropped.
//! - Equalities: $x_0 = \hat x$ and the linearised dynamics $x_{k+1} = A_k x_k + B_k u_k + c_k$
//!   (unicycle with first-order actuators, linearised about a turning reference).
//! - Inequalities: box bounds on $u_k$, a speed range on $v_k$, the slackened contouring band
//!   $|n_k^T (p_k - r_k)| \le e_{\max} + \sigma_k$ as two one-sided rows (infinite other side),
//!   and $\sigma_k \ge 0$.
//!
//! The robot starts outside the contouring band, turned away from the path and slower than the
//! reference, so during the transient slacks and input bounds are active: a representative, not
//! a trivial, QP.

use crate::csc::CscMatrix;
use crate::problem::QpProblem;

/// States per stage.
pub const NX: usize = 6;
/// Inputs per stage.
pub const NU: usize = 3;
/// Time step of the synthetic dynamics, s.
const DT: f64 = 0.1;

/// Variable indices of one stage.
#[derive(Debug, Clone, Copy)]
struct Stage {
    x: usize,
    u: Option<usize>,
    slack: Option<usize>,
}

/// The synthetic MPC-shaped QP of the [module docs](self) for a horizon of `horizon` steps.
///
/// Deterministic: the same horizon always gives the same QP. Its size is $n = 10N + 6$
/// variables and $m = 13N + 6$ rows: $6(N+1)$ equalities, $3N$ input bounds, $N$ speed ranges,
/// $2N$ contouring rows and $N$ slack bounds.
pub fn mpc_like_qp(horizon: usize) -> QpProblem {
    let n_stages = horizon + 1;
    let mut stages = Vec::with_capacity(n_stages);
    let mut next = 0;
    for k in 0..n_stages {
        let x = next;
        next += NX;
        let slack = (k >= 1).then(|| {
            next += 1;
            next - 1
        });
        let u = (k < horizon).then(|| {
            next += NU;
            next - NU
        });
        stages.push(Stage { x, u, slack });
    }
    let n = next;

    // Reference: an arc of constant curvature at 1.8 m/s (within the 2 m/s speed bound: a
    // reference the robot cannot follow would keep the slacks active at every stage, which a
    // tuned MPC avoids, and which makes OSQP need thousands of iterations).
    let v_ref = 1.8;
    let curvature = 0.2;
    let reference = |k: usize| -> [f64; NX] {
        let t = k as f64 * DT;
        let th = curvature * v_ref * t;
        let (px, py) = if curvature == 0.0 {
            (v_ref * t, 0.0)
        } else {
            (th.sin() / curvature, (1.0 - th.cos()) / curvature)
        };
        [px, py, th, v_ref, curvature * v_ref, v_ref * t]
    };

    let q_diag = [10.0, 10.0, 2.0, 1.0, 0.5, 0.1];
    let q_xy = 2.0; // off-diagonal coupling of p_x and p_y
    let r_diag = [0.5, 0.5, 0.1];
    let (rho, eps_slack) = (50.0, 0.1);

    let mut p_trip = Vec::new();
    let mut q = vec![0.0; n];
    for (k, st) in stages.iter().enumerate() {
        if k >= 1 {
            let r = reference(k);
            for (j, (&qj, &rj)) in q_diag.iter().zip(&r).enumerate() {
                // (1/2) z^T P z with P = 2Q for (x - r)^T Q (x - r).
                p_trip.push((st.x + j, st.x + j, 2.0 * qj));
                q[st.x + j] -= 2.0 * qj * rj;
            }
            p_trip.push((st.x, st.x + 1, 2.0 * q_xy));
            q[st.x] -= 2.0 * q_xy * r[1];
            q[st.x + 1] -= 2.0 * q_xy * r[0];
        }
        if let Some(u) = st.u {
            for (j, &rj) in r_diag.iter().enumerate() {
                p_trip.push((u + j, u + j, 2.0 * rj));
            }
        }
        if let Some(s) = st.slack {
            p_trip.push((s, s, 2.0 * eps_slack));
            q[s] += rho;
        }
    }

    let mut a_trip = Vec::new();
    let (mut l, mut u) = (Vec::new(), Vec::new());
    let mut row = 0;
    let mut push_row = |entries: &[(usize, f64)], lo: f64, hi: f64, row: &mut usize| {
        for &(c, v) in entries {
            a_trip.push((*row, c, v));
        }
        l.push(lo);
        u.push(hi);
        *row += 1;
    };

    // Initial state: 0.4 m off the path (outside the 0.25 m band), heading 0.3 rad away from
    // it, slower than the reference.
    let x_hat = [0.0, -0.4, -0.3, 1.0, 0.0, 0.0];
    for (j, &xj) in x_hat.iter().enumerate() {
        push_row(&[(stages[0].x + j, 1.0)], xj, xj, &mut row);
    }

    // Dynamics, linearised about the reference: x+ = A x + B u + c.
    let (tau_v, tau_w, gain) = (0.4, 0.3, 1.0);
    for k in 0..horizon {
        let (st, nx) = (stages[k], stages[k + 1]);
        let uk = st.u.expect("stages before the last have inputs");
        let r = reference(k);
        let (th, v) = (r[2], r[3]);
        let (c, s) = (th.cos(), th.sin());
        // Rows: A x_k + B u_k - x_{k+1} = -c_k (equalities).
        let rows: [Vec<(usize, f64)>; NX] = [
            vec![
                (st.x, 1.0),
                (st.x + 2, -DT * s * v),
                (st.x + 3, DT * c),
                (nx.x, -1.0),
            ],
            vec![
                (st.x + 1, 1.0),
                (st.x + 2, DT * c * v),
                (st.x + 3, DT * s),
                (nx.x + 1, -1.0),
            ],
            vec![(st.x + 2, 1.0), (st.x + 4, DT), (nx.x + 2, -1.0)],
            vec![
                (st.x + 3, 1.0 - DT / tau_v),
                (uk, DT * gain / tau_v),
                (nx.x + 3, -1.0),
            ],
            vec![
                (st.x + 4, 1.0 - DT / tau_w),
                (uk + 1, DT * gain / tau_w),
                (nx.x + 4, -1.0),
            ],
            vec![(st.x + 5, 1.0), (uk + 2, DT), (nx.x + 5, -1.0)],
        ];
        // Affine terms of the linearisation of v cos th and v sin th about (th, v):
        // v cos th ≈ c v - v s th + v s th, v sin th ≈ s v + v c th - v c th.
        let affine = [-DT * s * v * th, DT * c * v * th, 0.0, 0.0, 0.0, 0.0];
        for (entries, &b) in rows.iter().zip(&affine) {
            push_row(entries, b, b, &mut row);
        }
    }

    // Input boxes.
    let (u_lo, u_hi) = ([-2.0, -1.5, 0.0], [2.0, 1.5, 3.0]);
    for st in &stages {
        if let Some(uk) = st.u {
            for (j, (&lo, &hi)) in u_lo.iter().zip(&u_hi).enumerate() {
                push_row(&[(uk + j, 1.0)], lo, hi, &mut row);
            }
        }
    }

    // Speed range, contouring band with slack, slack sign.
    let e_max = 0.25;
    for (k, st) in stages.iter().enumerate().skip(1) {
        let sk = st.slack.expect("stages after the first have slacks");
        push_row(&[(st.x + 3, 1.0)], -1.0, 2.0, &mut row);
        let r = reference(k);
        let (nxv, nyv) = (-r[2].sin(), r[2].cos()); // path normal
        let d = nxv * r[0] + nyv * r[1];
        push_row(
            &[(st.x, nxv), (st.x + 1, nyv), (sk, -1.0)],
            f64::NEG_INFINITY,
            d + e_max,
            &mut row,
        );
        push_row(
            &[(st.x, nxv), (st.x + 1, nyv), (sk, 1.0)],
            d - e_max,
            f64::INFINITY,
            &mut row,
        );
        push_row(&[(sk, 1.0)], 0.0, f64::INFINITY, &mut row);
    }

    let m = row;
    QpProblem {
        p: CscMatrix::from_triplets(n, n, &p_trip).expect("indices are in range by construction"),
        q,
        a: CscMatrix::from_triplets(m, n, &a_trip).expect("indices are in range by construction"),
        l,
        u,
    }
}

/// The QP of [`mpc_like_qp`] in stage-wise form: the same cost, dynamics, bounds and slackened
/// band, with the fixed initial state eliminated (stage 0 has no state; $A_0 \hat x + c_0$ is its
/// $b_0$), so the variables are $u_0, x_1, u_1, \sigma_1, \dots, x_N, \sigma_N$ and the optimum is
/// that of [`mpc_like_qp`] without $x_0$ (tested).
#[allow(clippy::needless_range_loop)] // index loops over the dense blocks, as written above
pub fn mpc_like_ocp(horizon: usize) -> crate::ocp::OcpQp {
    use crate::ocp::{OcpQp, OcpStage};
    let v_ref = 1.8;
    let curvature = 0.2;
    let reference = |k: usize| -> [f64; NX] {
        let t = k as f64 * DT;
        let th = curvature * v_ref * t;
        [
            th.sin() / curvature,
            (1.0 - th.cos()) / curvature,
            th,
            v_ref,
            curvature * v_ref,
            v_ref * t,
        ]
    };
    let q_diag = [10.0, 10.0, 2.0, 1.0, 0.5, 0.1];
    let q_xy = 2.0;
    let r_diag = [0.5, 0.5, 0.1];
    let (rho, eps_slack) = (50.0, 0.1);
    let (tau_v, tau_w, gain) = (0.4, 0.3, 1.0);
    let x_hat = [0.0, -0.4, -0.3, 1.0, 0.0, 0.0];
    let (u_lo, u_hi) = ([-2.0, -1.5, 0.0], [2.0, 1.5, 3.0]);
    let e_max = 0.25;
    let mut stages = Vec::with_capacity(horizon + 1);
    for k in 0..=horizon {
        let nx = if k == 0 { 0 } else { NX };
        let (nu, nx_next) = if k < horizon { (NU, NX) } else { (0, 0) };
        let mut st = OcpStage::new(nx, nu, nx_next, 0, usize::from(k >= 1));
        if k >= 1 {
            let r = reference(k);
            for j in 0..NX {
                st.q_mat[j * NX + j] = 2.0 * q_diag[j];
                st.q_vec[j] = -2.0 * q_diag[j] * r[j];
            }
            st.q_mat[1] = 2.0 * q_xy;
            st.q_mat[NX] = 2.0 * q_xy;
            st.q_vec[0] -= 2.0 * q_xy * r[1];
            st.q_vec[1] -= 2.0 * q_xy * r[0];
            st.lbx[3] = -1.0;
            st.ubx[3] = 2.0;
            let (nxv, nyv) = (-r[2].sin(), r[2].cos());
            let d = nxv * r[0] + nyv * r[1];
            st.cs[0] = nxv;
            st.cs[1] = nyv;
            st.ls[0] = d - e_max;
            st.us[0] = d + e_max;
            st.z_lin[0] = rho;
            st.z_quad[0] = 2.0 * eps_slack;
        }
        if k < horizon {
            for j in 0..NU {
                st.r_mat[j * NU + j] = 2.0 * r_diag[j];
                st.lbu[j] = u_lo[j];
                st.ubu[j] = u_hi[j];
            }
            let r = reference(k);
            let (th, v) = (r[2], r[3]);
            let (c, s) = (th.cos(), th.sin());
            let mut a = [[0.0; NX]; NX];
            a[0][0] = 1.0;
            a[0][2] = -DT * s * v;
            a[0][3] = DT * c;
            a[1][1] = 1.0;
            a[1][2] = DT * c * v;
            a[1][3] = DT * s;
            a[2][2] = 1.0;
            a[2][4] = DT;
            a[3][3] = 1.0 - DT / tau_v;
            a[4][4] = 1.0 - DT / tau_w;
            a[5][5] = 1.0;
            let mut b = [[0.0; NU]; NX];
            b[3][0] = DT * gain / tau_v;
            b[4][1] = DT * gain / tau_w;
            b[5][2] = DT;
            // x_{k+1} = A x_k + B u_k + c_k with c_k the affine term of mpc_like_qp's rows
            // (there: A x + B u − x' = affine, so c = −affine).
            let c_aff = [DT * s * v * th, -DT * c * v * th, 0.0, 0.0, 0.0, 0.0];
            for i in 0..NX {
                st.b_vec[i] = c_aff[i];
                if k == 0 {
                    st.b_vec[i] += (0..NX).map(|j| a[i][j] * x_hat[j]).sum::<f64>();
                } else {
                    for j in 0..NX {
                        st.a[i * NX + j] = a[i][j];
                    }
                }
                for j in 0..NU {
                    st.b[i * NU + j] = b[i][j];
                }
            }
        }
        stages.push(st);
    }
    OcpQp { stages }
}
