//! robosuite 1.5's BASIC composite controller for one arm, natively: the OSC_POSE arm part
//! (`controllers/parts/arm/osc.py`, fixed impedance, delta input in the base frame, no
//! interpolator, decoupled position / orientation) and the GRIP gripper part
//! (`parts/gripper/simple_grip.py`), run over every substep of a control step around
//! `mj_step1` / `mj_step2`, exactly where robosuite's `MujocoEnv.step` (lite physics) runs them.
// Index loops mirror the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]
// `x.max(lo).min(hi)` is numpy's clip (no panic on NaN or an inverted range, unlike clamp).
#![allow(clippy::manual_clamp)]
use crate::linalg;
use crate::mujoco::{mj_fullM, mj_jacSite, mj_step1, mj_step2, MjData, MjModel};
use crate::rotation::{axisangle2quat, orientation_error, quat2mat};

/// Maximum arm joints (robosuite's arms have 6 or 7).
pub const MAX_ARM: usize = 8;
/// Maximum gripper actuators.
pub const MAX_GRIP: usize = 8;

/// The arrays of `mjData` / `mjModel` the controller touches, as exposed by the mujoco Python
/// bindings (numpy views into MuJoCo's own buffers), with their lengths.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct Arrays {
    pub qpos: *const f64,
    pub nq: usize,
    pub qvel: *const f64,
    pub nv: usize,
    pub ctrl: *mut f64,
    pub nu: usize,
    pub qfrc_bias: *const f64,
    pub site_xpos: *const f64,
    pub site_xmat: *const f64,
    pub nsite: usize,
    pub qm: *const f64,
    pub nm: usize,
    pub actuator_ctrlrange: *const f64,
}

/// The OSC_POSE gains and scalings (robosuite's controller attributes of the same names).
#[repr(C)]
#[derive(Clone, Copy)]
pub struct Params {
    pub kp: [f64; 6],
    pub kd: [f64; 6],
    pub input_min: [f64; 6],
    pub input_max: [f64; 6],
    pub output_min: [f64; 6],
    pub output_max: [f64; 6],
    /// `nullspace_torques`' joint_kp (robosuite: 10).
    pub nullspace_kp: f64,
    /// `uncouple_pos_ori`.
    pub uncouple: i32,
    pub substeps: i32,
}

/// Which bodies of the model the controller drives.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct Layout {
    pub eef_site: i32,
    pub base_site: i32,
    pub n_arm: usize,
    pub qpos_idx: [i32; MAX_ARM],
    pub qvel_idx: [i32; MAX_ARM],
    pub arm_act: [i32; MAX_ARM],
    pub n_grip: usize,
    pub grip_act: [i32; MAX_GRIP],
}

/// One arm's controller state: the goal of the current control step and scratch buffers.
pub struct Osc {
    m: *const MjModel,
    d: *mut MjData,
    a: Arrays,
    p: Params,
    l: Layout,
    initial_joint: [f64; MAX_ARM],
    goal_pos: [f64; 3],
    goal_ori: [f64; 9],
    grip_ctrl: [f64; MAX_GRIP],
    jacp: Vec<f64>,
    jacr: Vec<f64>,
    full_m: Vec<f64>,
    /// Torques of the last controller evaluation (before actuator clipping).
    pub torques: [f64; MAX_ARM],
}

/// The state the controller reads at one substep (robosuite's `Controller.update` and
/// `update_origin`).
struct State {
    ref_pos: [f64; 3],
    ref_ori: [f64; 9],
    ref_pos_vel: [f64; 3],
    ref_ori_vel: [f64; 3],
    base_pos_vel: [f64; 3],
    base_ori_vel: [f64; 3],
    origin_pos: [f64; 3],
    origin_ori: [f64; 9],
    jfull: [f64; 6 * MAX_ARM],
    mass: [f64; MAX_ARM * MAX_ARM],
    joint_pos: [f64; MAX_ARM],
    joint_vel: [f64; MAX_ARM],
}

fn check_index(what: &str, i: i32, len: usize) -> Result<usize, String> {
    if i < 0 || i as usize >= len {
        Err(format!("{what} index {i} out of range 0..{len}"))
    } else {
        Ok(i as usize)
    }
}

impl Osc {
    /// Checks every index against the array lengths, so the unsafe reads below stay in bounds.
    ///
    /// # Safety
    /// `m` / `d` must be a live `mjModel` / `mjData` pair and every pointer in `a` must point to
    /// that pair's buffers with the lengths given, for as long as the controller is used.
    pub unsafe fn new(
        m: *const MjModel,
        d: *mut MjData,
        a: Arrays,
        p: Params,
        l: Layout,
    ) -> Result<Osc, String> {
        if m.is_null() || d.is_null() {
            return Err("null mjModel or mjData".into());
        }
        let ptrs = [
            a.qpos as usize,
            a.qvel as usize,
            a.ctrl as usize,
            a.qfrc_bias as usize,
            a.site_xpos as usize,
            a.site_xmat as usize,
            a.qm as usize,
            a.actuator_ctrlrange as usize,
        ];
        if ptrs.contains(&0) {
            return Err("a null array pointer".into());
        }
        if l.n_arm == 0 || l.n_arm > MAX_ARM {
            return Err(format!("{} arm joints (1..={MAX_ARM} supported)", l.n_arm));
        }
        if l.n_grip > MAX_GRIP {
            return Err(format!(
                "{} gripper actuators (at most {MAX_GRIP})",
                l.n_grip
            ));
        }
        if p.substeps < 1 {
            return Err(format!("substeps must be at least 1, got {}", p.substeps));
        }
        check_index("end-effector site", l.eef_site, a.nsite)?;
        check_index("base site", l.base_site, a.nsite)?;
        for k in 0..l.n_arm {
            check_index("arm qpos", l.qpos_idx[k], a.nq)?;
            check_index("arm qvel", l.qvel_idx[k], a.nv)?;
            check_index("arm actuator", l.arm_act[k], a.nu)?;
        }
        for k in 0..l.n_grip {
            check_index("gripper actuator", l.grip_act[k], a.nu)?;
        }
        Ok(Osc {
            m,
            d,
            a,
            p,
            l,
            initial_joint: [0.0; MAX_ARM],
            goal_pos: [0.0; 3],
            goal_ori: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            grip_ctrl: [0.0; MAX_GRIP],
            jacp: vec![0.0; 3 * a.nv],
            jacr: vec![0.0; 3 * a.nv],
            full_m: vec![0.0; a.nv * a.nv],
            torques: [0.0; MAX_ARM],
        })
    }

    /// The joint configuration the nullspace term pulls toward (robosuite's
    /// `controller.initial_joint`, set at every reset).
    pub fn set_initial_joint(&mut self, q: &[f64]) {
        let n = self.l.n_arm;
        self.initial_joint[..n].copy_from_slice(&q[..n]);
    }

    fn site(&self, id: i32) -> ([f64; 3], [f64; 9]) {
        let i = id as usize;
        let mut pos = [0.0; 3];
        let mut mat = [0.0; 9];
        // SAFETY: `id` was checked against nsite in `new`; the buffers hold nsite*3 / nsite*9.
        unsafe {
            pos.copy_from_slice(std::slice::from_raw_parts(self.a.site_xpos.add(3 * i), 3));
            mat.copy_from_slice(std::slice::from_raw_parts(self.a.site_xmat.add(9 * i), 9));
        }
        (pos, mat)
    }

    /// Site velocity as robosuite's `get_site_xvelp/xvelr`: the full site Jacobian times qvel.
    /// Leaves the Jacobians in `self.jacp` / `self.jacr`.
    fn site_velocity(&mut self, id: i32) -> ([f64; 3], [f64; 3]) {
        let nv = self.a.nv;
        // SAFETY: jacp / jacr hold 3*nv; `id` is a checked site index; m and d are live.
        unsafe {
            mj_jacSite(
                self.m,
                self.d,
                self.jacp.as_mut_ptr(),
                self.jacr.as_mut_ptr(),
                id,
            );
        }
        // SAFETY: qvel holds nv entries.
        let qvel = unsafe { std::slice::from_raw_parts(self.a.qvel, nv) };
        let mut vp = [0.0; 3];
        let mut vr = [0.0; 3];
        linalg::matvec(&self.jacp, qvel, 3, nv, &mut vp);
        linalg::matvec(&self.jacr, qvel, 3, nv, &mut vr);
        (vp, vr)
    }

    fn read_state(&mut self) -> State {
        let n = self.l.n_arm;
        let nv = self.a.nv;
        let (origin_pos, origin_ori) = self.site(self.l.base_site);
        let (ref_pos, ref_ori) = self.site(self.l.eef_site);
        let (base_pos_vel, base_ori_vel) = self.site_velocity(self.l.base_site);
        let (ref_pos_vel, ref_ori_vel) = self.site_velocity(self.l.eef_site);
        let mut jfull = [0.0; 6 * MAX_ARM];
        for r in 0..3 {
            for (k, &c) in self.l.qvel_idx[..n].iter().enumerate() {
                jfull[r * n + k] = self.jacp[r * nv + c as usize];
                jfull[(3 + r) * n + k] = self.jacr[r * nv + c as usize];
            }
        }
        // SAFETY: full_m holds nv*nv; qm holds nM entries of this model.
        unsafe { mj_fullM(self.m, self.full_m.as_mut_ptr(), self.a.qm) };
        let mut mass = [0.0; MAX_ARM * MAX_ARM];
        for (i, &ri) in self.l.qvel_idx[..n].iter().enumerate() {
            for (j, &cj) in self.l.qvel_idx[..n].iter().enumerate() {
                mass[i * n + j] = self.full_m[ri as usize * nv + cj as usize];
            }
        }
        let mut joint_pos = [0.0; MAX_ARM];
        let mut joint_vel = [0.0; MAX_ARM];
        // SAFETY: indices checked against nq / nv in `new`.
        unsafe {
            for k in 0..n {
                joint_pos[k] = *self.a.qpos.add(self.l.qpos_idx[k] as usize);
                joint_vel[k] = *self.a.qvel.add(self.l.qvel_idx[k] as usize);
            }
        }
        State {
            ref_pos,
            ref_ori,
            ref_pos_vel,
            ref_ori_vel,
            base_pos_vel,
            base_ori_vel,
            origin_pos,
            origin_ori,
            jfull,
            mass,
            joint_pos,
            joint_vel,
        }
    }

    /// OSC `set_goal` for a delta action in the base frame ("achieved" goal update): the goal
    /// is the current end-effector pose in the base frame moved by the scaled action.
    fn set_goal(&mut self, s: &State, action: &[f64; 6]) {
        let p = &self.p;
        let mut scaled = [0.0; 6];
        for i in 0..6 {
            let scale =
                (p.output_max[i] - p.output_min[i]).abs() / (p.input_max[i] - p.input_min[i]).abs();
            let out_t = (p.output_max[i] + p.output_min[i]) / 2.0;
            let in_t = (p.input_max[i] + p.input_min[i]) / 2.0;
            let a = action[i].max(p.input_min[i]).min(p.input_max[i]);
            scaled[i] = (a - in_t) * scale + out_t;
        }
        let ro = &s.origin_ori;
        // world_to_origin_frame: R_o^T p - R_o^T o (pose_inv, then the pose product).
        for i in 0..3 {
            let mut a = 0.0;
            let mut b = 0.0;
            for k in 0..3 {
                a += ro[k * 3 + i] * s.ref_pos[k];
                b += ro[k * 3 + i] * s.origin_pos[k];
            }
            self.goal_pos[i] = a + (-b) + scaled[i];
        }
        // goal_origin_to_eef_pose()[:3, :3] = R_o^T R_ee; goal_ori = R(delta) @ that.
        let mut rel = [0.0; 9];
        for i in 0..3 {
            for j in 0..3 {
                let mut acc = 0.0;
                for k in 0..3 {
                    acc += ro[k * 3 + i] * s.ref_ori[k * 3 + j];
                }
                rel[i * 3 + j] = acc;
            }
        }
        let rot = quat2mat(axisangle2quat([scaled[3], scaled[4], scaled[5]]));
        linalg::matmul(&rot, &rel, 3, 3, 3, &mut self.goal_ori);
    }

    /// OSC `run_controller`: torques for the current state and goal (before actuator clipping).
    fn compute(&mut self, s: &State) -> Result<(), String> {
        let n = self.l.n_arm;
        let p = self.p;
        let ro = &s.origin_ori;
        let mut desired_pos = [0.0; 3];
        let mut desired_ori = [0.0; 9];
        for i in 0..3 {
            let mut acc = 0.0;
            for k in 0..3 {
                acc += ro[i * 3 + k] * self.goal_pos[k];
            }
            desired_pos[i] = s.origin_pos[i] + acc;
        }
        linalg::matmul(ro, &self.goal_ori, 3, 3, 3, &mut desired_ori);
        let ori_error = orientation_error(&desired_ori, &s.ref_ori);
        let mut force = [0.0; 3];
        let mut torque = [0.0; 3];
        for i in 0..3 {
            let pos_err = desired_pos[i] - s.ref_pos[i];
            let vel_pos_err = -(s.ref_pos_vel[i] - s.base_pos_vel[i]);
            force[i] = pos_err * p.kp[i] + vel_pos_err * p.kd[i];
            let vel_ori_err = -(s.ref_ori_vel[i] - s.base_ori_vel[i]);
            torque[i] = ori_error[i] * p.kp[3 + i] + vel_ori_err * p.kd[3 + i];
        }
        // opspace_matrices
        let mut minv = [0.0; MAX_ARM * MAX_ARM];
        let mut work = [0.0; MAX_ARM * MAX_ARM];
        if !linalg::inverse(&s.mass, n, &mut minv, &mut work) {
            return Err("singular arm mass matrix".into());
        }
        let j = &s.jfull[..6 * n];
        let mut jminv = [0.0; 6 * MAX_ARM];
        linalg::matmul(j, &minv, 6, n, n, &mut jminv);
        let mut lfull_inv = [0.0; 36];
        linalg::matmul_bt(&jminv[..6 * n], j, 6, n, 6, &mut lfull_inv);
        let mut lpos_inv = [0.0; 9];
        let mut lori_inv = [0.0; 9];
        for r in 0..3 {
            for c in 0..3 {
                lpos_inv[r * 3 + c] = lfull_inv[r * 6 + c];
                lori_inv[r * 3 + c] = lfull_inv[(3 + r) * 6 + 3 + c];
            }
        }
        let mut lfull = [0.0; 36];
        let mut lpos = [0.0; 9];
        let mut lori = [0.0; 9];
        linalg::pinv_sym(&lfull_inv, 6, &mut lfull);
        linalg::pinv_sym(&lpos_inv, 3, &mut lpos);
        linalg::pinv_sym(&lori_inv, 3, &mut lori);
        // Jbar = Minv J^T lambda_full (n x 6); nullspace = I - Jbar J (n x n)
        let mut minv_jt = [0.0; MAX_ARM * 6];
        linalg::matmul_bt(&minv[..n * n], j, n, n, 6, &mut minv_jt);
        let mut jbar = [0.0; MAX_ARM * 6];
        linalg::matmul(&minv_jt[..n * 6], &lfull, n, 6, 6, &mut jbar);
        let mut jbar_j = [0.0; MAX_ARM * MAX_ARM];
        linalg::matmul(&jbar[..n * 6], j, n, 6, n, &mut jbar_j);
        let mut nullspace = [0.0; MAX_ARM * MAX_ARM];
        for r in 0..n {
            for c in 0..n {
                let id = if r == c { 1.0 } else { 0.0 };
                nullspace[r * n + c] = id - jbar_j[r * n + c];
            }
        }
        let mut wrench = [0.0; 6];
        if p.uncouple != 0 {
            let mut f = [0.0; 3];
            let mut t = [0.0; 3];
            linalg::matvec(&lpos, &force, 3, 3, &mut f);
            linalg::matvec(&lori, &torque, 3, 3, &mut t);
            wrench[..3].copy_from_slice(&f);
            wrench[3..].copy_from_slice(&t);
        } else {
            let desired = [
                force[0], force[1], force[2], torque[0], torque[1], torque[2],
            ];
            linalg::matvec(&lfull, &desired, 6, 6, &mut wrench);
        }
        let mut tau = [0.0; MAX_ARM];
        linalg::matvec_t(j, &wrench, 6, n, &mut tau);
        // nullspace_torques
        let kp = p.nullspace_kp;
        let kv = kp.sqrt() * 2.0;
        let mut target = [0.0; MAX_ARM];
        for k in 0..n {
            target[k] = kp * (self.initial_joint[k] - s.joint_pos[k]) - kv * s.joint_vel[k];
        }
        let mut pose = [0.0; MAX_ARM];
        linalg::matvec(&s.mass[..n * n], &target[..n], n, n, &mut pose);
        let mut null_tau = [0.0; MAX_ARM];
        linalg::matvec_t(&nullspace[..n * n], &pose[..n], n, n, &mut null_tau);
        for k in 0..n {
            // SAFETY: qvel indices checked against nv (qfrc_bias has nv entries).
            let bias = unsafe { *self.a.qfrc_bias.add(self.l.qvel_idx[k] as usize) };
            self.torques[k] = tau[k] + bias + null_tau[k];
        }
        if self.torques[..n].iter().any(|t| !t.is_finite()) {
            return Err("non-finite OSC torques".into());
        }
        Ok(())
    }

    fn ctrlrange(&self, act: i32) -> (f64, f64) {
        // SAFETY: actuator indices checked against nu; ctrlrange holds nu*2 entries.
        unsafe {
            let r = self.a.actuator_ctrlrange.add(2 * act as usize);
            (*r, *r.add(1))
        }
    }

    /// GRIP controller output for robosuite's formatted gripper action (`format_action`'s
    /// result): `bias + weight * clip(a, -1, 1)` over each actuator's ctrlrange.
    pub fn set_gripper(&mut self, formatted: &[f64]) -> Result<(), String> {
        if formatted.len() != self.l.n_grip {
            return Err(format!(
                "gripper action has {} values, the gripper has {} actuators",
                formatted.len(),
                self.l.n_grip
            ));
        }
        for k in 0..self.l.n_grip {
            let (lo, hi) = self.ctrlrange(self.l.grip_act[k]);
            let bias = 0.5 * (hi + lo);
            let weight = 0.5 * (hi - lo);
            let a = formatted[k].max(-1.0).min(1.0);
            self.grip_ctrl[k] = bias + weight * a;
        }
        Ok(())
    }

    fn write_ctrl(&mut self) {
        for k in 0..self.l.n_arm {
            let act = self.l.arm_act[k];
            let (lo, hi) = self.ctrlrange(act);
            let v = self.torques[k].max(lo).min(hi);
            // SAFETY: act checked against nu.
            unsafe { *self.a.ctrl.add(act as usize) = v };
        }
        for k in 0..self.l.n_grip {
            let act = self.l.grip_act[k];
            let (lo, hi) = self.ctrlrange(act);
            let v = self.grip_ctrl[k].max(lo).min(hi);
            // SAFETY: act checked against nu.
            unsafe { *self.a.ctrl.add(act as usize) = v };
        }
    }

    /// The controller once, at the current (already forwarded) state: goal from `action`, then
    /// the torques (for the fidelity test against robosuite's `run_controller`).
    pub fn torques_at(&mut self, action: &[f64; 6]) -> Result<&[f64], String> {
        let s = self.read_state();
        self.set_goal(&s, action);
        self.compute(&s)?;
        Ok(&self.torques[..self.l.n_arm])
    }

    /// One control step: per substep `mj_step1`, the controller (goal set at the first
    /// substep), the actuator commands, `mj_step2`.
    pub fn step(&mut self, action: &[f64; 6], gripper: &[f64]) -> Result<(), String> {
        self.set_gripper(gripper)?;
        for i in 0..self.p.substeps {
            // SAFETY: m and d are the live pair given to `new`.
            unsafe { mj_step1(self.m, self.d) };
            let s = self.read_state();
            if i == 0 {
                self.set_goal(&s, action);
            }
            self.compute(&s)?;
            self.write_ctrl();
            // SAFETY: as above.
            unsafe { mj_step2(self.m, self.d) };
        }
        Ok(())
    }
}
