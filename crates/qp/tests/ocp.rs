//! The stage-wise description: validation errors and the sparse form it derives.

mod common;

use common::{OcpDims, random_ocp};
use fastslow_qp::{OcpQp, OcpStage, QpError, objective_value};

fn small() -> OcpQp {
    let mut s0 = OcpStage::new(2, 1, 2, 1, 1);
    s0.q_mat = vec![2.0, 0.5, 0.5, 1.0];
    s0.r_mat = vec![1.0];
    s0.a = vec![1.0, 0.1, 0.0, 1.0];
    s0.b = vec![0.0, 0.1];
    let mut s1 = OcpStage::new(2, 0, 0, 0, 0);
    s1.q_mat = vec![1.0, 0.0, 0.0, 1.0];
    s1.q_vec = vec![0.3, -0.2];
    OcpQp {
        stages: vec![s0, s1],
    }
}

#[test]
fn a_consistent_problem_validates_and_has_the_documented_layout() {
    let ocp = small();
    ocp.validate().unwrap();
    // Stage 0: x (2), u (1), σ (1); stage 1: x (2).
    assert_eq!(ocp.nvar(), 6);
    assert_eq!(ocp.var_offsets(1).x, 4);
    // Stage 0: 2 dynamics + 2 + 1 box + 1 general + 3 soft rows; stage 1: 2 box rows.
    assert_eq!(ocp.nrow(), 11);
    assert_eq!(ocp.row_offset(1), 9);
    let qp = ocp.to_qp_problem().unwrap();
    qp.validate().unwrap();
    assert_eq!((qp.n(), qp.m()), (6, 11));
}

#[test]
fn dimension_mismatches_are_named() {
    let mut ocp = small();
    ocp.stages[0].q_vec.push(1.0);
    let e = ocp.validate().unwrap_err();
    assert!(
        matches!(&e, QpError::Dimension(m) if m.contains("q_vec")),
        "{e}"
    );

    let mut ocp = small();
    // Dynamics that lead to 3 states while the next stage has 2.
    ocp.stages[0].b_vec.push(0.0);
    assert!(matches!(ocp.validate(), Err(QpError::Dimension(_))));

    let mut ocp = small();
    // Dynamics on the last stage.
    ocp.stages[1].b_vec = vec![0.0];
    assert!(matches!(ocp.validate(), Err(QpError::Dimension(_))));

    assert!(matches!(
        OcpQp { stages: vec![] }.validate(),
        Err(QpError::Dimension(_))
    ));
}

#[test]
fn bad_data_is_named() {
    let mut ocp = small();
    ocp.stages[0].a[1] = f64::NAN;
    let e = ocp.validate().unwrap_err();
    assert!(matches!(&e, QpError::Data(m) if m.contains("a[1]")), "{e}");

    let mut ocp = small();
    ocp.stages[0].lg[0] = 1.0;
    ocp.stages[0].ug[0] = 0.0;
    let e = ocp.validate().unwrap_err();
    assert!(matches!(&e, QpError::Data(m) if m.contains("g[0]")), "{e}");

    let mut ocp = small();
    ocp.stages[0].q_mat[1] = 0.7; // Q[0][1] ≠ Q[1][0]
    assert!(matches!(ocp.validate(), Err(QpError::Data(_))));

    let mut ocp = small();
    ocp.stages[0].z_quad[0] = -1.0;
    assert!(matches!(ocp.validate(), Err(QpError::Data(_))));

    let mut ocp = small();
    ocp.stages[1].lbx[0] = f64::INFINITY;
    assert!(matches!(ocp.validate(), Err(QpError::Data(_))));
    assert!(ocp.to_qp_problem().is_err());
}

/// The sparse form has the same objective as the stage-wise one at any point, and its rows
/// read what the module docs say.
#[test]
fn sparse_form_matches_the_stagewise_problem() {
    for seed in 0..50 {
        let ocp = random_ocp(
            seed,
            OcpDims {
                stages: 1 + (seed as usize % 7),
                nx_max: 4,
                nu_max: 3,
            },
        );
        let qp = ocp.to_qp_problem().unwrap();
        qp.validate().unwrap();
        let z: Vec<f64> = (0..qp.n())
            .map(|i| ((i * 7 + seed as usize) % 11) as f64 / 5.0 - 1.0)
            .collect();
        let a = ocp.objective(&z);
        let b = objective_value(&qp.p, &qp.q, &z);
        assert!(
            (a - b).abs() < 1e-10 * (1.0 + a.abs()),
            "seed {seed}: {a} vs {b}"
        );
        // Dynamics rows: x_{k+1} − A x − B u.
        let az = qp.a.mul_vec(&z);
        for k in 0..ocp.len() - 1 {
            let st = &ocp.stages[k];
            let (o, o1, r0) = (
                ocp.var_offsets(k),
                ocp.var_offsets(k + 1),
                ocp.row_offset(k),
            );
            for i in 0..st.nx_next() {
                let mut v = z[o1.x + i];
                for j in 0..st.nx {
                    v -= st.a[i * st.nx + j] * z[o.x + j];
                }
                for j in 0..st.nu {
                    v -= st.b[i * st.nu + j] * z[o.u + j];
                }
                assert!((az[r0 + i] - v).abs() < 1e-12);
                assert_eq!(qp.l[r0 + i], st.b_vec[i]);
                assert_eq!(qp.u[r0 + i], st.b_vec[i]);
            }
        }
    }
}
