//! The full simulated scene: both NAO arms on their servos, the two pads on
//! their compliant mounts, the rigid box under gravity on a support, and
//! the pads' load cells, stepped at a fixed rate.
//!
//! **Coordinates** (`u` = their rates): the box (6: centre-of-mass
//! translation and rotation, world), the arm joints (the robot's `dof`), the
//! two mount tilts of each pad (4). The pad–box contacts, the support and
//! the servos act on them through their Jacobians; the mount spring on the
//! tilts. Masses: the box (uniform cuboid inertia about the CoM), the
//! servos' reflected inertias (diagonal), a small pad inertia per tilt.
//!
//! **Integrator**: linearly implicit (Rosenbrock–) Euler at a fixed step:
//! `(M − h D − h² K) u⁺ = M u + h f − h D u`, `x⁺ = x ⊕ h u⁺`, with `f` the
//! generalised forces at the step's start and `K = ∂f/∂x`, `D = ∂f/∂u`
//! the linearisation of the contacts (from the pressure field's moments:
//! the normal pressure's stiffness, and friction's dependence on the slip
//! velocity, exact below the regularisation velocity; friction's dependence
//! on the penetration is left out of `K`), the support points and the
//! servos. The rubber contact is
//! very stiff (≈ 3·10⁶ N/m for a flat pad) against a 100 g box, so an
//! explicit step would need ≈ 1 µs; the implicit step is stable at 1 ms and
//! damps the contact's own (kHz) vibration, which the quasi-static
//! experiments do not depend on. Geometric stiffness (the Jacobians'
//! change over a step) is neglected.
//!
//! **Deterministic**: the state evolves without randomness; the load-cell
//! noise comes from a ChaCha8 stream seeded by the scene's seed.

use nalgebra::{
    DMatrix, DVector, Isometry3, Matrix3, Matrix6xX, Point3, Rotation3, SMatrix, Translation3,
    UnitQuaternion, Vector2, Vector3,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::contact::{ContactModel, ContactParams, ContactResult, FacePlane, PointMoments};
use super::mount::{Mount, MountParams};
use super::servo::ServoParams;
use super::{BodyVelocity, SimError, Truth, param};
use crate::math::skew;
use crate::pad::Side;
use crate::robot::{Robot, Workspace};
use crate::sensing::PadSample;
use crate::sensing::model::{PadSensorModel, SensorParams};

/// The box as simulated (the plan's `box` entry).
#[derive(Debug, Clone, PartialEq)]
pub struct BoxParams {
    /// Mass, kg.
    pub mass: f64,
    /// Edge lengths in the box frame (x depth, y width between the gripped
    /// faces at mid-height, z height), m.
    pub size: [f64; 3],
    /// Centre of mass in the box frame, m.
    pub com_offset: [f64; 3],
    /// Tilt of the gripped side faces from vertical, deg (> 0: narrower at
    /// the top).
    pub side_tilt_deg: f64,
}

/// The support the box stands on at the start: a horizontal plane under it.
#[derive(Debug, Clone, PartialEq)]
pub struct SupportParams {
    /// Normal stiffness per box corner, N/m (default 2e4: a wooden table
    /// under a cardboard corner; sag 12 µm per corner for 100 g).
    pub stiffness: f64,
    /// Normal damping per corner, N·s/m (default 20).
    pub damping: f64,
    /// Box–support friction coefficient (default 0.4).
    pub friction: f64,
    /// Friction regularisation velocity, m/s (default 1e-3).
    pub slip_velocity: f64,
    /// Speed at which a released support moves down, m/s (default 0.1).
    pub release_speed: f64,
}

impl Default for SupportParams {
    fn default() -> Self {
        Self {
            stiffness: 2e4,
            damping: 20.0,
            friction: 0.4,
            slip_velocity: 1e-3,
            release_speed: 0.1,
        }
    }
}

/// The pad's mount dynamics beyond [`MountParams`]' spring and stop.
#[derive(Debug, Clone, PartialEq)]
pub struct MountDynamics {
    /// Inertia of the pad about each tilt axis, kg·m² (default 1e-5: a
    /// 20 g plate and cells 15 mm from the pivot; estimate).
    pub inertia: f64,
    /// Viscous damping of each tilt, N·m·s/rad (default 2e-3: damping
    /// ratio ≈ 0.45 with the spring; estimate).
    pub damping: f64,
    /// Stiffness of the hard stop beyond the limit, N·m/rad (default 50).
    pub stop_stiffness: f64,
}

impl Default for MountDynamics {
    fn default() -> Self {
        Self {
            inertia: 1e-5,
            damping: 2e-3,
            stop_stiffness: 50.0,
        }
    }
}

/// Everything that defines a scene besides the robot.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneParams {
    /// Integration step, s (default 1/1020: 12 steps per 85 Hz control
    /// period, finer than 1 kHz).
    pub dt: f64,
    /// Gravity, m/s² along world −z (default 9.81).
    pub gravity: f64,
    pub contact: ContactParams,
    pub mount: MountParams,
    pub mount_dynamics: MountDynamics,
    /// One servo per joint, in q order.
    pub servos: Vec<ServoParams>,
    pub support: SupportParams,
    pub box_params: BoxParams,
    /// Load-cell model of both pads (each draws its own errors).
    pub sensor: SensorParams,
    /// HX711 sample rate, Hz (default 80).
    pub sample_rate: f64,
    /// Seed of the load-cell errors (streams 1, 2, as `padgrip synth
    /// calibration --seed`) and of their noise (stream 3).
    pub seed: u64,
}

impl SceneParams {
    /// Defaults for `robot` and a box.
    pub fn new(robot: &Robot, box_params: BoxParams, mu: f64, seed: u64) -> Self {
        let servos = robot
            .effort
            .iter()
            .zip(&robot.velocity)
            .map(|(&e, &v)| ServoParams::from_limits(e, v))
            .collect();
        Self {
            dt: 1.0 / 1020.0,
            gravity: 9.81,
            contact: ContactParams {
                friction: mu,
                // Creep at the Coulomb limit 10 µm/s: a held box creeps
                // < 0.1 mm over an experiment (1e-3, the contact module's
                // default, lets it creep millimetres).
                slip_velocity: 1e-5,
                ..ContactParams::default()
            },
            mount: MountParams::from_geometry(&robot.pad),
            mount_dynamics: MountDynamics::default(),
            servos,
            support: SupportParams::default(),
            box_params,
            sensor: SensorParams::default(),
            sample_rate: 80.0,
            seed,
        }
    }

    /// Check every field; the error names it.
    pub fn validate(&self, dof: usize) -> Result<(), SimError> {
        if !(self.dt.is_finite() && self.dt > 0.0 && self.dt <= 0.002) {
            return param("dt", format!("must be in (0, 0.002] s, got {}", self.dt));
        }
        if !(self.gravity.is_finite() && self.gravity >= 0.0) {
            return param("gravity", format!("must be >= 0, got {}", self.gravity));
        }
        self.contact.validate()?;
        self.mount.validate()?;
        if self.servos.len() != dof {
            return param(
                "servos",
                format!("{} servos for {dof} joints", self.servos.len()),
            );
        }
        for s in &self.servos {
            s.validate()?;
        }
        let b = &self.box_params;
        if !(b.mass.is_finite() && b.mass > 0.0) {
            return param("box.mass", format!("must be > 0 kg, got {}", b.mass));
        }
        if b.size.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return param("box.size", "every edge must be > 0 m");
        }
        let t = b.side_tilt_deg.to_radians();
        if !(t.abs() < 0.8 && 0.5 * b.size[1] > 0.5 * b.size[2] * t.tan().abs()) {
            return param(
                "box.side_tilt_deg",
                "the sides must not cross within the box height",
            );
        }
        let m = &self.mount_dynamics;
        if !(m.inertia > 0.0 && m.damping >= 0.0 && m.stop_stiffness > 0.0) {
            return param("mount_dynamics", "inertia > 0, damping >= 0, stop > 0");
        }
        let s = &self.support;
        if !(s.stiffness > 0.0 && s.damping >= 0.0 && s.friction >= 0.0 && s.slip_velocity > 0.0) {
            return param(
                "support",
                "stiffness, slip_velocity > 0; damping, friction >= 0",
            );
        }
        if !(self.sample_rate > 0.0 && self.sample_rate <= 1.0 / self.dt) {
            return param("sample_rate", "must be in (0, 1/dt]");
        }
        self.sensor.validate()?;
        Ok(())
    }
}

/// The box's geometry in its own frame (origin between the pads at
/// mid-height of the gripped faces).
#[derive(Debug, Clone, PartialEq)]
struct BoxShape {
    /// Left (+y) and right (−y) gripped faces, box frame.
    faces: [FacePlane; 2],
    /// The 8 corners, box frame.
    corners: [Vector3<f64>; 8],
    /// Inertia about the CoM, box frame.
    inertia: Matrix3<f64>,
    com: Vector3<f64>,
}

impl BoxShape {
    fn new(b: &BoxParams) -> Self {
        let [d, w, h] = b.size;
        let t = b.side_tilt_deg.to_radians();
        let face = |sign: f64| {
            // Outward normal (0, ±cos t, sin t); x along the box depth.
            let z = Vector3::new(0.0, sign * t.cos(), t.sin());
            let x = Vector3::x();
            let y = z.cross(&x);
            let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
            FacePlane {
                pose: Isometry3::from_parts(
                    Translation3::new(0.0, sign * 0.5 * w, 0.0),
                    UnitQuaternion::from_rotation_matrix(&rot),
                ),
                half_extents: Vector2::new(0.5 * d, 0.5 * h / t.cos()),
            }
        };
        let yb = 0.5 * w + 0.5 * h * t.tan();
        let yt = 0.5 * w - 0.5 * h * t.tan();
        let mut corners = [Vector3::zeros(); 8];
        let mut i = 0;
        for (z, y) in [(-0.5 * h, yb), (0.5 * h, yt)] {
            for sx in [-1.0, 1.0] {
                for sy in [-1.0, 1.0] {
                    corners[i] = Vector3::new(sx * 0.5 * d, sy * y, z);
                    i += 1;
                }
            }
        }
        let m = b.mass;
        let inertia = Matrix3::from_diagonal(&Vector3::new(
            m / 12.0 * (w * w + h * h),
            m / 12.0 * (d * d + h * h),
            m / 12.0 * (d * d + w * w),
        ));
        Self {
            faces: [face(1.0), face(-1.0)],
            corners,
            inertia,
            com: Vector3::from(b.com_offset),
        }
    }
}

/// The scene's inputs besides what `SceneParams::validate` checks: arms
/// of at most 8 joints (the contact block's size), `q0` finite and one per
/// joint.
fn check_inputs(robot: &Robot, params: &SceneParams, q0: &[f64]) -> Result<(), SimError> {
    let dof = robot.dof();
    params.validate(dof)?;
    for side in Side::BOTH {
        if robot.arm(side).q_range.len() > 8 {
            return param("robot", "the simulator takes arms of at most 8 joints");
        }
    }
    if q0.len() != dof || q0.iter().any(|v| !v.is_finite()) {
        return param("q0", format!("needs {dof} finite joint angles"));
    }
    Ok(())
}

/// Height of the support plane under the box at `box_pose`, world z, m:
/// at its lowest corner(s), sagged by their share of the box's weight (the
/// box starts in equilibrium on it).
fn support_height(shape: &BoxShape, box_pose: &Isometry3<f64>, params: &SceneParams) -> f64 {
    let lowest = shape
        .corners
        .iter()
        .map(|c| (box_pose * Point3::from(*c)).z)
        .fold(f64::INFINITY, f64::min);
    let bottoms = shape
        .corners
        .iter()
        .filter(|c| ((box_pose * Point3::from(**c)).z - lowest).abs() < 1e-6)
        .count()
        .max(1);
    let sag = params.box_params.mass * params.gravity / (bottoms as f64 * params.support.stiffness);
    lowest + sag
}

/// One pad's sampled load cells.
#[derive(Debug, Clone)]
struct PadSensor {
    model: PadSensorModel,
    samples: Vec<PadSample>,
}

/// The state and buffers of a running scene.
#[derive(Debug, Clone)]
pub struct Scene {
    pub params: SceneParams,
    shape: BoxShape,
    contact: ContactModel,
    mount: Mount,
    dof: usize,
    arm_ranges: [std::ops::Range<usize>; 2],
    pad_links: [usize; 2],
    pad_offsets: [Isometry3<f64>; 2],
    /// Time since the start, s.
    pub t: f64,
    steps: u64,
    /// Joint angles, rates, servo setpoints and the latest command, rad.
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub setpoint: Vec<f64>,
    pub command: Vec<f64>,
    /// Mount tilts (α, β) and their rates.
    pub tilt: [Vector2<f64>; 2],
    pub tilt_rate: [Vector2<f64>; 2],
    /// Box CoM position, rotation (box frame), velocity, angular velocity.
    pub com: Vector3<f64>,
    pub rotation: UnitQuaternion<f64>,
    pub velocity: Vector3<f64>,
    pub angular_velocity: Vector3<f64>,
    /// Height of the support plane, m (world z); `None` once it is gone.
    pub support_z: Option<f64>,
    support_release: Option<f64>,
    sensors: [PadSensor; 2],
    next_sample: f64,
    noise: ChaCha8Rng,
    ws: Workspace,
    jac: Matrix6xX<f64>,
    results: [ContactResult; 2],
    pad_poses: [Isometry3<f64>; 2],
    support_force: f64,
    system: StepSystem,
}

/// Box coordinates (CoM translation, rotation) at the start of the state.
const NB: usize = 6;

impl Scene {
    /// A scene with the arms at rest at `q0` (setpoints there too) and the
    /// box at rest at `box_pose` (box frame, world) standing on a support
    /// plane under its lowest corner, in equilibrium.
    pub fn new(
        robot: &Robot,
        params: SceneParams,
        q0: &[f64],
        box_pose: &Isometry3<f64>,
    ) -> Result<Self, SimError> {
        check_inputs(robot, &params, q0)?;
        let dof = robot.dof();
        let contact = ContactModel::new(&robot.pad, params.contact.clone())?;
        let mount = Mount::new(params.mount.clone())?;
        let shape = BoxShape::new(&params.box_params);
        let com = box_pose * Point3::from(shape.com);
        let support_z = support_height(&shape, box_pose, &params);
        let sensors = crate::sensing::session::sensors(&robot.pad, &params.sensor, params.seed)?;
        let mut noise = ChaCha8Rng::seed_from_u64(params.seed);
        noise.set_stream(3);
        let mut scene = Self {
            params,
            shape,
            contact,
            mount,
            dof,
            arm_ranges: Side::BOTH.map(|side| robot.arm(side).q_range.clone()),
            pad_links: Side::BOTH.map(|side| robot.arm(side).pad_link),
            pad_offsets: Side::BOTH.map(|side| robot.arm(side).pad_offset),
            t: 0.0,
            steps: 0,
            q: q0.to_vec(),
            qd: vec![0.0; dof],
            setpoint: q0.to_vec(),
            command: q0.to_vec(),
            tilt: [Vector2::zeros(); 2],
            tilt_rate: [Vector2::zeros(); 2],
            com: com.coords,
            rotation: box_pose.rotation,
            velocity: Vector3::zeros(),
            angular_velocity: Vector3::zeros(),
            support_z: Some(support_z),
            support_release: None,
            sensors: sensors.map(|model| PadSensor {
                model,
                samples: Vec::new(),
            }),
            next_sample: 0.0,
            noise,
            ws: robot.workspace(),
            jac: robot.jacobian_buffer(),
            results: [ContactResult::default(), ContactResult::default()],
            pad_poses: [Isometry3::identity(); 2],
            support_force: 0.0,
            system: StepSystem::new(NB + dof + 4),
        };
        scene.refresh(robot);
        Ok(scene)
    }

    /// The two pads' sensor models (their errors are what a calibration of
    /// this seed removes).
    pub fn sensor_models(&self) -> [&PadSensorModel; 2] {
        [&self.sensors[0].model, &self.sensors[1].model]
    }

    /// Set the joint command (rad, q order; non-finite entries keep the
    /// previous command).
    pub fn set_command(&mut self, q: &[f64]) {
        for (c, v) in self.command.iter_mut().zip(q) {
            if v.is_finite() {
                *c = *v;
            }
        }
    }

    /// Start lowering the support at `release_speed` (the experimenter
    /// takes the table away, handing the box's weight to the pads); it is
    /// gone once 5 cm below where it was. A box not held rides down on it.
    pub fn release_support(&mut self) {
        if self.support_release.is_none() {
            self.support_release = self.support_z;
        }
    }

    /// Take the support away at once (the box falls unless held).
    pub fn remove_support(&mut self) {
        self.support_z = None;
    }

    /// Box frame pose, world.
    pub fn box_pose(&self) -> Isometry3<f64> {
        let origin = self.com - self.rotation * self.shape.com;
        Isometry3::from_parts(Translation3::from(origin), self.rotation)
    }

    /// Samples taken since the last call, per pad.
    pub fn take_samples(&mut self) -> [Vec<PadSample>; 2] {
        [
            std::mem::take(&mut self.sensors[0].samples),
            std::mem::take(&mut self.sensors[1].samples),
        ]
    }

    /// The contact of a pad at the current state.
    pub fn contact_result(&self, side: Side) -> &ContactResult {
        &self.results[side.index()]
    }

    /// Ground truth at the current state.
    pub fn truth(&self) -> Truth {
        let r = &self.results;
        Truth {
            box_pose: self.box_pose(),
            box_linear_velocity: self.velocity,
            box_angular_velocity: self.angular_velocity,
            pad_poses: self.pad_poses,
            mount_tilt: [
                [self.tilt[0].x, self.tilt[0].y],
                [self.tilt[1].x, self.tilt[1].y],
            ],
            normal_force: [r[0].normal_force, r[1].normal_force],
            cop: [r[0].cop.map(|p| [p.x, p.y]), r[1].cop.map(|p| [p.x, p.y])],
            support_force: self.support_force,
            q_actual: self.q.clone(),
        }
    }

    /// Box velocity field.
    fn box_velocity(&self) -> BodyVelocity {
        BodyVelocity {
            point: self.com,
            linear: self.velocity,
            angular: self.angular_velocity,
        }
    }

    /// Nominal pad frame (hand) and actual pad frame (after the tilt) of
    /// pad `i`, after `fk`.
    fn pad_frames(&self, i: usize) -> (Isometry3<f64>, Isometry3<f64>) {
        let hand = self.ws.frames.poses[self.pad_links[i]] * self.pad_offsets[i];
        (hand, self.mount.pad_pose(&hand, &self.tilt[i]))
    }

    /// Gripped face `i` of the box at pose `bp`, world.
    fn face(&self, i: usize, bp: &Isometry3<f64>) -> FacePlane {
        FacePlane {
            pose: bp * self.shape.faces[i].pose,
            half_extents: self.shape.faces[i].half_extents,
        }
    }

    /// Kinematics and contacts at the current state (no time step).
    fn refresh(&mut self, robot: &Robot) {
        let _ = robot.fk(&self.q, &mut self.ws);
        let bp = self.box_pose();
        let bv = self.box_velocity();
        for i in 0..2 {
            let (_, pose) = self.pad_frames(i);
            self.pad_poses[i] = pose;
            let face = self.face(i, &bp);
            let pv = BodyVelocity::zero();
            self.contact
                .evaluate_into(&pose, &pv, &face, &bv, &mut self.results[i]);
        }
    }

    /// Advance by one step `params.dt`: every part of the scene adds its
    /// mass, forces and linearisation to the step's system at the step's
    /// start (box, servos, mounts, pad contacts, support), the system is
    /// solved for the new velocities, the positions are integrated and the
    /// load cells sampled.
    pub fn step(&mut self, robot: &Robot) -> Result<(), SimError> {
        let h = self.params.dt;
        // Servo setpoints follow the command at the speed limit.
        for j in 0..self.dof {
            self.setpoint[j] =
                self.params.servos[j].advance_setpoint(self.setpoint[j], self.command[j], h);
        }
        robot
            .fk(&self.q, &mut self.ws)
            .map_err(|e| SimError::Param {
                field: "q",
                reason: e.to_string(),
            })?;
        let mut sys = std::mem::take(&mut self.system);
        sys.begin(self);
        self.add_box(&mut sys);
        self.add_servos(&mut sys);
        self.add_mounts(&mut sys);
        self.add_contacts(robot, &mut sys);
        self.add_support(&mut sys);
        let solved = sys.solve(h, self.t);
        if solved.is_ok() {
            self.integrate(&sys.rhs);
        }
        self.system = sys;
        solved?;
        self.sample_cells();
        Ok(())
    }

    /// The box: mass, gravity, gyroscopic term (its rotational inertia is
    /// the system's full block `inertia_w`).
    fn add_box(&self, sys: &mut StepSystem) {
        let bm = self.params.box_params.mass;
        let rot = self.rotation.to_rotation_matrix();
        sys.inertia_w = rot.matrix() * self.shape.inertia * rot.matrix().transpose();
        for k in 0..3 {
            sys.mass[k] = bm;
        }
        sys.f[2] -= bm * self.params.gravity;
        let w = self.angular_velocity;
        let gyro = -w.cross(&(sys.inertia_w * w));
        for k in 0..3 {
            sys.f[3 + k] += gyro[k];
        }
    }

    /// The servos: reflected inertia, torque and its linearisation.
    fn add_servos(&self, sys: &mut StepSystem) {
        for j in 0..self.dof {
            let s = &self.params.servos[j];
            let (tau, dq, dqd) = s.torque(self.setpoint[j], self.q[j], self.qd[j]);
            sys.mass[NB + j] = s.inertia;
            sys.f[NB + j] += tau;
            sys.k[(NB + j, NB + j)] += dq;
            sys.d[(NB + j, NB + j)] += dqd;
        }
    }

    /// The mount springs, dampers and stops on the four tilts.
    fn add_mounts(&self, sys: &mut StepSystem) {
        let it = NB + self.dof;
        let md = &self.params.mount_dynamics;
        let (km, lim) = (self.params.mount.stiffness, self.params.mount.limit);
        for i in 0..2 {
            for a in 0..2 {
                let c = it + 2 * i + a;
                let th = self.tilt[i][a];
                sys.mass[c] = md.inertia;
                sys.f[c] += -km * th - md.damping * self.tilt_rate[i][a];
                sys.k[(c, c)] -= km;
                sys.d[(c, c)] -= md.damping;
                if th.abs() > lim {
                    sys.f[c] -= md.stop_stiffness * (th - lim.copysign(th));
                    sys.k[(c, c)] -= md.stop_stiffness;
                }
            }
        }
    }

    /// Both pad–box contacts.
    fn add_contacts(&mut self, robot: &Robot, sys: &mut StepSystem) {
        let bp = self.box_pose();
        let bv = self.box_velocity();
        for i in 0..2 {
            self.add_contact(robot, i, &bp, &bv, sys);
        }
    }

    /// Pad `i`'s contact with the box (at pose `bp`, velocity `bv`):
    /// evaluated at the current state into `results[i]`, its generalised
    /// forces and linearisation added on the box, the arm's joints and the
    /// pad's tilts.
    fn add_contact(
        &mut self,
        robot: &Robot,
        i: usize,
        bp: &Isometry3<f64>,
        bv: &BodyVelocity,
        sys: &mut StepSystem,
    ) {
        let (hand, pose) = self.pad_frames(i);
        self.pad_poses[i] = pose;
        let o = pose.translation.vector;
        let jp = self.pad_jacobian(robot, i, &hand, &o);
        let range = self.arm_ranges[i].clone();
        let na = range.len();
        let mut upad = SMatrix::<f64, 10, 1>::zeros();
        for (c, j) in range.enumerate() {
            upad[c] = self.qd[j];
        }
        upad[na] = self.tilt_rate[i].x;
        upad[na + 1] = self.tilt_rate[i].y;
        let twist = jp * upad;
        let pv = BodyVelocity {
            point: o,
            linear: Vector3::new(twist[0], twist[1], twist[2]),
            angular: Vector3::new(twist[3], twist[4], twist[5]),
        };
        let face = self.face(i, bp);
        self.contact
            .evaluate_into(&pose, &pv, &face, bv, &mut self.results[i]);
        let res = &self.results[i];
        if res.active_points == 0 {
            return;
        }
        // Generalised forces.
        let fb = res.force_on_box;
        let mb = res.moment_on_box_about(&self.com);
        for k in 0..3 {
            sys.f[k] += fb[k];
            sys.f[3 + k] += mb[k];
        }
        let mp = res.moment_on_pad_about(&o);
        let wpad = nalgebra::Vector6::new(-fb[0], -fb[1], -fb[2], mp[0], mp[1], mp[2]);
        let gp = jp.transpose() * wpad;
        let (idx, m) = self.contact_coordinates(i);
        for c in 0..na + 2 {
            sys.f[idx[NB + c]] += gp[c];
        }
        let nrm = face.normal();
        let e_b = o - self.com;
        let (k_sub, d_sub) = contact_linearisation(
            &res.stiffness_moments,
            &res.damping_moments,
            &nrm,
            &e_b,
            &jp,
            na + 2,
        );
        sys.add_block(&idx[..m], &k_sub, &d_sub);
    }

    /// Pad `i`'s twist Jacobian (about its origin `o`, world) on the pad's
    /// coordinates: the arm's joints then the two tilts. `hand` is the
    /// nominal pad frame; needs `fk` at the current joints.
    fn pad_jacobian(
        &mut self,
        robot: &Robot,
        i: usize,
        hand: &Isometry3<f64>,
        o: &Vector3<f64>,
    ) -> SMatrix<f64, 6, 10> {
        let pivot = self.mount.pivot(hand);
        robot.point_jacobian(&self.ws, self.pad_links[i], o, &mut self.jac);
        let range = self.arm_ranges[i].clone();
        let na = range.len();
        let mut jp = SMatrix::<f64, 6, 10>::zeros();
        for (c, j) in range.enumerate() {
            jp.set_column(c, &self.jac.column(j));
        }
        let axes = self.mount.axes(hand, self.tilt[i].x);
        for (a, ax) in axes.iter().enumerate() {
            let v = ax.cross(&(o - pivot));
            for k in 0..3 {
                jp[(k, na + a)] = v[k];
                jp[(3 + k, na + a)] = ax[k];
            }
        }
        jp
    }

    /// The scene coordinates of pad `i`'s contact block (box 0..6, the
    /// arm's joints, its tilts) and how many there are.
    fn contact_coordinates(&self, i: usize) -> ([usize; MAX_CONTACT_COLUMNS], usize) {
        let it = NB + self.dof;
        let range = self.arm_ranges[i].clone();
        let na = range.len();
        let mut idx = [0usize; MAX_CONTACT_COLUMNS];
        for (c, slot) in idx.iter_mut().enumerate().take(NB) {
            *slot = c;
        }
        for (c, j) in range.enumerate() {
            idx[NB + c] = NB + j;
        }
        idx[NB + na] = it + 2 * i;
        idx[NB + na + 1] = it + 2 * i + 1;
        (idx, NB + na + 2)
    }

    /// The support plane under the box corners (penalty normal force,
    /// regularised friction), then its descent once released.
    fn add_support(&mut self, sys: &mut StepSystem) {
        self.support_force = 0.0;
        let Some(z0) = self.support_z else {
            return;
        };
        let bp = self.box_pose();
        let sp = &self.params.support;
        let v_support = if self.support_release.is_some() {
            -sp.release_speed
        } else {
            0.0
        };
        for c in &self.shape.corners {
            let x = (bp * Point3::from(*c)).coords;
            let pen = z0 - x.z;
            if pen <= 0.0 {
                continue;
            }
            let r = x - self.com;
            let v = self.velocity + self.angular_velocity.cross(&r);
            // Damping on the velocity relative to the (possibly
            // descending) support.
            let fn_ = (sp.stiffness * pen - sp.damping * (v.z - v_support)).max(0.0);
            let vt = Vector3::new(v.x, v.y, 0.0);
            let speed = vt.norm();
            let cf = sp.friction * fn_ / speed.max(sp.slip_velocity);
            let force = Vector3::new(0.0, 0.0, fn_) - vt * cf;
            self.support_force += fn_;
            let mom = r.cross(&force);
            for k in 0..3 {
                sys.f[k] += force[k];
                sys.f[3 + k] += mom[k];
            }
            // Linearisation on the box coordinates: normal row
            // J = [ẑ, r × ẑ], tangential G = [I, −[r]×] projected.
            let jn = SMatrix::<f64, 1, 6>::from_row_slice(&[0.0, 0.0, 1.0, r.y, -r.x, 0.0]);
            let mut g = SMatrix::<f64, 3, 6>::zeros();
            g.fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&Matrix3::identity());
            g.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-skew(&r)));
            let pt = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.0));
            let kn = -(jn.transpose() * jn) * sp.stiffness;
            let dn = -(jn.transpose() * jn) * sp.damping - g.transpose() * pt * g * cf;
            for a in 0..6 {
                for b in 0..6 {
                    sys.k[(a, b)] += kn[(a, b)];
                    sys.d[(a, b)] += dn[(a, b)];
                }
            }
        }
        if let Some(start) = self.support_release {
            let z = z0 - self.params.support.release_speed * self.params.dt;
            self.support_z = (z > start - 0.05).then_some(z);
        }
    }

    /// Positions from the new velocities `un`: `x⁺ = x ⊕ h u⁺`.
    fn integrate(&mut self, un: &DVector<f64>) {
        let h = self.params.dt;
        let it = NB + self.dof;
        self.velocity = Vector3::new(un[0], un[1], un[2]);
        self.angular_velocity = Vector3::new(un[3], un[4], un[5]);
        self.com += self.velocity * h;
        self.rotation = UnitQuaternion::from_scaled_axis(self.angular_velocity * h) * self.rotation;
        for j in 0..self.dof {
            self.qd[j] = un[NB + j];
            self.q[j] += h * self.qd[j];
        }
        for i in 0..2 {
            self.tilt_rate[i] = Vector2::new(un[it + 2 * i], un[it + 2 * i + 1]);
            self.tilt[i] += self.tilt_rate[i] * h;
        }
        self.steps += 1;
        self.t = self.steps as f64 * h;
    }

    /// Load cells: a conversion every 1/sample_rate from the contact at
    /// the step's start.
    fn sample_cells(&mut self) {
        while self.t >= self.next_sample {
            let t_us = (self.next_sample * 1e6).round() as u64;
            for i in 0..2 {
                let counts = self.contact.raw_counts(
                    &self.results[i],
                    &self.sensors[i].model,
                    &mut self.noise,
                );
                self.sensors[i].samples.push(PadSample { t_us, counts });
            }
            self.next_sample += 1.0 / self.params.sample_rate;
        }
    }

    /// Advance by `duration` (whole steps, rounded to the nearest).
    pub fn advance(&mut self, robot: &Robot, duration: f64) -> Result<(), SimError> {
        let n = (duration / self.params.dt).round() as u64;
        for _ in 0..n {
            self.step(robot)?;
        }
        self.refresh(robot);
        Ok(())
    }
}

/// The linear system of one implicit step on the scene's coordinates (box
/// 6, joints, tilts 4): what each part of the scene adds at the step's
/// start, solved as `(M − h D − h² K) u⁺ = M u + h f − h D u`. Its buffers
/// live in the scene (no allocation on the 1 kHz path but Cholesky's).
#[derive(Debug, Clone, Default)]
struct StepSystem {
    /// Generalised forces, N and N·m.
    f: DVector<f64>,
    /// `K = ∂f/∂x` and `D = ∂f/∂u`.
    k: DMatrix<f64>,
    d: DMatrix<f64>,
    /// Diagonal masses, kg and kg·m² (0 on the box's rotation: its inertia
    /// is the full block `inertia_w`).
    mass: DVector<f64>,
    /// The box's inertia about its CoM, world, kg·m².
    inertia_w: Matrix3<f64>,
    /// Velocities at the step's start.
    u: DVector<f64>,
    /// The step matrix; the right-hand side, then the new velocities.
    a: DMatrix<f64>,
    rhs: DVector<f64>,
}

impl StepSystem {
    fn new(n: usize) -> Self {
        Self {
            f: DVector::zeros(n),
            k: DMatrix::zeros(n, n),
            d: DMatrix::zeros(n, n),
            mass: DVector::zeros(n),
            inertia_w: Matrix3::zeros(),
            u: DVector::zeros(n),
            a: DMatrix::zeros(n, n),
            rhs: DVector::zeros(n),
        }
    }

    /// Clear the forces, masses and linearisation; take the scene's
    /// velocities.
    fn begin(&mut self, scene: &Scene) {
        let n = NB + scene.dof + 4;
        if self.f.len() != n || self.a.nrows() != n || self.rhs.len() != n {
            *self = Self::new(n);
        }
        self.f.fill(0.0);
        self.k.fill(0.0);
        self.d.fill(0.0);
        self.mass.fill(0.0);
        let it = NB + scene.dof;
        self.u.fixed_rows_mut::<3>(0).copy_from(&scene.velocity);
        self.u
            .fixed_rows_mut::<3>(3)
            .copy_from(&scene.angular_velocity);
        for j in 0..scene.dof {
            self.u[NB + j] = scene.qd[j];
        }
        for i in 0..2 {
            self.u[it + 2 * i] = scene.tilt_rate[i].x;
            self.u[it + 2 * i + 1] = scene.tilt_rate[i].y;
        }
    }

    /// Add a contact block on the scene coordinates `idx`.
    fn add_block(&mut self, idx: &[usize], k_sub: &ContactBlock, d_sub: &ContactBlock) {
        for (a, &ra) in idx.iter().enumerate() {
            for (b, &cb) in idx.iter().enumerate() {
                self.k[(ra, cb)] += k_sub[(a, b)];
                self.d[(ra, cb)] += d_sub[(a, b)];
            }
        }
    }

    /// `a = M − h D − h² K`.
    fn fill(&self, a: &mut DMatrix<f64>, h: f64) {
        let n = self.f.len();
        debug_assert!(a.shape() == self.d.shape() && a.shape() == self.k.shape());
        let hh = h * h;
        for ((a, d), k) in a
            .as_mut_slice()
            .iter_mut()
            .zip(self.d.as_slice())
            .zip(self.k.as_slice())
        {
            *a = -h * d - hh * k;
        }
        for r in 0..n {
            a[(r, r)] += self.mass[r];
        }
        for r in 0..3 {
            for c in 0..3 {
                a[(3 + r, 3 + c)] += self.inertia_w[(r, c)];
            }
        }
    }

    /// Solve for the new velocities into `rhs`; `t` (the step's start, s)
    /// names a failure.
    fn solve(&mut self, h: f64, t: f64) -> Result<(), SimError> {
        let n = self.f.len();
        let mut a = std::mem::take(&mut self.a);
        self.fill(&mut a, h);
        self.d.mul_to(&self.u, &mut self.rhs);
        let w = Vector3::new(self.u[3], self.u[4], self.u[5]);
        let iw = self.inertia_w * w;
        for k in 0..n {
            let extra = if (3..6).contains(&k) { iw[k - 3] } else { 0.0 };
            self.rhs[k] = self.mass[k] * self.u[k] + extra + h * self.f[k] - h * self.rhs[k];
        }
        match a.cholesky() {
            Some(c) => {
                c.solve_mut(&mut self.rhs);
                self.a = c.unpack();
            }
            None => {
                let mut a = DMatrix::zeros(n, n);
                self.fill(&mut a, h);
                self.a = a.clone();
                self.rhs = a.lu().solve(&self.rhs).ok_or(SimError::Singular { t })?;
            }
        }
        if self.rhs.iter().any(|v| !v.is_finite()) {
            return Err(SimError::Diverged { t });
        }
        Ok(())
    }
}

/// Columns of the contact linearisation at most: the box (6), an arm of up
/// to 8 joints, the pad's two tilts.
pub const MAX_CONTACT_COLUMNS: usize = 16;

/// The contact's stiffness and damping on the coordinates of the pad twist
/// Jacobian `jp` (6 × m, m ≤ 10): the first 6 coordinates are the box twist
/// about its CoM, the next m those `jp` maps to the pad twist about its
/// origin. Returns `(Tᵀ K₁₂ T, Tᵀ D₁₂ T)` on those 6 + m coordinates.
///
/// Per point at arm `a` (from the pad origin; `e_b` = pad origin − box
/// CoM), the penetration changes by `L·(ξ_b, ξ_p)`, `L = [n, (a + e_b) × n,
/// −n, −a × n]`, so `K₁₂ = −Σ k dA Lᵀ L`; the slip velocity is `H·(ξ_b,
/// ξ_p)`, `H = [−I, [a + e_b]×, I, −[a]×]`, and friction's linearisation is
/// `D₁₂ = −Σ c Hᵀ P_t H`, `P_t = I − n nᵀ`. Both are affine in `a`:
/// `L = ℓ₀ + aᵀ G`, `G = [0, [n]×, 0, −[n]×]`, and `H = H₀ + [a]× Y`, `Y =
/// [0, I, 0, −I]`, so the sums are exact in the moments `m0, m1, m2`:
/// `Σ w LᵀL = m0 ℓ₀ᵀℓ₀ + ℓ₀ᵀ(Gᵀm1)ᵀ + (Gᵀm1)ℓ₀ + Gᵀ m2 G` and
/// `Σ c HᵀP_tH = m0 H₀ᵀP_tH₀ + H₀ᵀP_t[m1]×Y + (…)ᵀ + Yᵀ Q Y` with
/// `Q = Σ c [a]×ᵀ P_t [a]× = tr(m2) I − m2 − [n]× m2 [n]×ᵀ`.
///
/// Both are formed on the contact's own coordinates directly, as `Tᵀ K₁₂ T =
/// −Vᵀ R V` and `Tᵀ D₁₂ T = −Wᵀ S W` with `T = diag(I₆, jp[:, ..m])`: `V =
/// [ℓ₀; G] T` (4 × (6 + m)), `R = [m0, m1ᵀ; m1, m2]`, `W = [H₀; Y] T` (6 ×
/// (6 + m)), `S = [m0 P_t, P_t [m1]×; [m1]×ᵀ P_t, Q]`: the same sums,
/// mapped through the pad Jacobian before they are multiplied out (the
/// upper triangle, mirrored).
pub fn contact_linearisation(
    stiffness: &PointMoments,
    damping: &PointMoments,
    n: &Vector3<f64>,
    e_b: &Vector3<f64>,
    jp: &SMatrix<f64, 6, 10>,
    m: usize,
) -> (ContactBlock, ContactBlock) {
    let frame = ContactFrame { n, e_b, jp, m };
    (
        frame.stiffness_block(stiffness),
        frame.damping_block(damping),
    )
}

/// What both blocks of [`contact_linearisation`] are built on: the face
/// normal, the pad origin's offset from the box CoM and the pad Jacobian's
/// first `m` columns.
struct ContactFrame<'a> {
    n: &'a Vector3<f64>,
    e_b: &'a Vector3<f64>,
    jp: &'a SMatrix<f64, 6, 10>,
    m: usize,
}

impl ContactFrame<'_> {
    /// The pad Jacobian's linear part, column c.
    fn jv(&self, c: usize) -> Vector3<f64> {
        Vector3::new(self.jp[(0, c)], self.jp[(1, c)], self.jp[(2, c)])
    }

    /// The pad Jacobian's angular part, column c.
    fn jw(&self, c: usize) -> Vector3<f64> {
        Vector3::new(self.jp[(3, c)], self.jp[(4, c)], self.jp[(5, c)])
    }

    /// The stiffness block `−Vᵀ R V`: V = [ℓ₀ T; G T], ℓ₀ T = [n, e_b × n,
    /// −nᵀ J_v], G T = [0, [n]×, −[n]× J_ω] (see [`contact_linearisation`]).
    fn stiffness_block(&self, stiffness: &PointMoments) -> ContactBlock {
        let (n, e_b, m, nc) = (self.n, self.e_b, self.m, NB + self.m);
        let (jv, jw) = (|c| self.jv(c), |c| self.jw(c));
        let mut k = ContactBlock::zeros();
        if stiffness.m0 > 0.0 {
            let nx = skew(n);
            let mut v = SMatrix::<f64, 4, MAX_CONTACT_COLUMNS>::zeros();
            let c1 = e_b.cross(n);
            for q in 0..3 {
                v[(0, q)] = n[q];
                v[(0, 3 + q)] = c1[q];
                for r in 0..3 {
                    v[(1 + r, 3 + q)] = nx[(r, q)];
                }
            }
            for c in 0..m {
                v[(0, NB + c)] = -n.dot(&jv(c));
                let g = -n.cross(&jw(c));
                for r in 0..3 {
                    v[(1 + r, NB + c)] = g[r];
                }
            }
            let (m0, m1, m2) = (stiffness.m0, stiffness.m1, stiffness.m2);
            let r = nalgebra::Matrix4::new(
                m0,
                m1[0],
                m1[1],
                m1[2],
                m1[0],
                m2[(0, 0)],
                m2[(0, 1)],
                m2[(0, 2)],
                m1[1],
                m2[(1, 0)],
                m2[(1, 1)],
                m2[(1, 2)],
                m1[2],
                m2[(2, 0)],
                m2[(2, 1)],
                m2[(2, 2)],
            );
            symmetric_product(&v, &(r * v), nc, &mut k);
        }
        k
    }

    /// The damping block `−Wᵀ S W`: W = [H₀ T; Y T], H₀ T = [−I, [e_b]×,
    /// J_v], Y T = [0, I, −J_ω] (see [`contact_linearisation`]).
    fn damping_block(&self, damping: &PointMoments) -> ContactBlock {
        let (n, e_b, m, nc) = (self.n, self.e_b, self.m, NB + self.m);
        let (jv, jw) = (|c| self.jv(c), |c| self.jw(c));
        let mut d = ContactBlock::zeros();
        if damping.m0 > 0.0 {
            let nx = skew(n);
            let mut w = SMatrix::<f64, 6, MAX_CONTACT_COLUMNS>::zeros();
            let eb = skew(e_b);
            for r in 0..3 {
                w[(r, r)] = -1.0;
                w[(3 + r, 3 + r)] = 1.0;
                for q in 0..3 {
                    w[(r, 3 + q)] = eb[(r, q)];
                }
            }
            for c in 0..m {
                let (a, b) = (jv(c), jw(c));
                for r in 0..3 {
                    w[(r, NB + c)] = a[r];
                    w[(3 + r, NB + c)] = -b[r];
                }
            }
            let pt = Matrix3::identity() - n * n.transpose();
            let m2 = damping.m2;
            let ptm1 = pt * skew(&damping.m1);
            let qm = Matrix3::identity() * m2.trace() - m2 - nx * m2 * nx.transpose();
            let mut sm = nalgebra::Matrix6::<f64>::zeros();
            sm.fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&(pt * damping.m0));
            sm.fixed_view_mut::<3, 3>(0, 3).copy_from(&ptm1);
            sm.fixed_view_mut::<3, 3>(3, 0).copy_from(&ptm1.transpose());
            sm.fixed_view_mut::<3, 3>(3, 3).copy_from(&qm);
            symmetric_product(&w, &(sm * w), nc, &mut d);
        }
        d
    }
}

/// `out = −Aᵀ B` on the leading `nc` × `nc` block for `B = S A`, `S`
/// symmetric: the upper triangle, mirrored.
fn symmetric_product<const R: usize>(
    a: &SMatrix<f64, R, MAX_CONTACT_COLUMNS>,
    b: &SMatrix<f64, R, MAX_CONTACT_COLUMNS>,
    nc: usize,
    out: &mut ContactBlock,
) {
    for c in 0..nc {
        for r in 0..=c {
            let v = -a.column(r).dot(&b.column(c));
            out[(r, c)] = v;
            out[(c, r)] = v;
        }
    }
}

/// A square block on the coordinates of one contact (box + one pad).
pub type ContactBlock = SMatrix<f64, MAX_CONTACT_COLUMNS, MAX_CONTACT_COLUMNS>;
