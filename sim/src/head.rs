//! The head's physics: the MJCF model in `sim/head.xml` stepped by MuJoCo. Joints are addressed
//! by [`Axis`]; torques go in, joint angles and velocities come out (radians, as MuJoCo).

use mujoco_rs::prelude::*;
use nod_core::Axis;
use std::sync::Arc;

/// The bundled MJCF model of the pan-tilt-roll head.
pub const HEAD_MJCF: &str = include_str!("../head.xml");

/// Why the head model could not be made.
#[derive(Debug, thiserror::Error)]
pub enum HeadError {
    /// MuJoCo refused the MJCF (its message).
    #[error("the head model could not be loaded: {0}")]
    Model(String),
    /// The model lacks a joint or actuator nod needs.
    #[error("the head model has no {kind} named `{name}`")]
    Missing {
        /// "joint" or "actuator".
        kind: &'static str,
        /// The name looked for.
        name: &'static str,
    },
}

/// Where each axis lives in MuJoCo's arrays.
#[derive(Debug, Clone, Copy)]
struct Slots {
    qpos: [usize; 3],
    qvel: [usize; 3],
    ctrl: [usize; 3],
}

/// The simulated head: model and state.
pub struct Head {
    data: MjData<Arc<MjModel>>,
    slots: Slots,
}

impl std::fmt::Debug for Head {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Head")
            .field("time_s", &self.time_s())
            .finish()
    }
}

impl Head {
    /// The bundled head.
    pub fn new() -> Result<Self, HeadError> {
        Self::from_mjcf(HEAD_MJCF)
    }

    /// A head from MJCF text, which must have hinge joints and motor actuators named `pitch`,
    /// `yaw` and `roll`.
    pub fn from_mjcf(xml: &str) -> Result<Self, HeadError> {
        let model = MjModel::from_xml_string(xml).map_err(|e| HeadError::Model(e.to_string()))?;
        let model = Arc::new(model);
        let mut slots = Slots {
            qpos: [0; 3],
            qvel: [0; 3],
            ctrl: [0; 3],
        };
        for (i, axis) in Axis::ALL.into_iter().enumerate() {
            let name = axis.name();
            let joint =
                model
                    .name_to_id(MjtObjBase::mjOBJ_JOINT, name)
                    .ok_or(HeadError::Missing {
                        kind: "joint",
                        name,
                    })?;
            let actuator =
                model
                    .name_to_id(MjtObjBase::mjOBJ_ACTUATOR, name)
                    .ok_or(HeadError::Missing {
                        kind: "actuator",
                        name,
                    })?;
            slots.qpos[i] = model.jnt_qposadr()[joint] as usize;
            slots.qvel[i] = model.jnt_dofadr()[joint] as usize;
            slots.ctrl[i] = actuator;
        }
        let mut data = MjData::new(model);
        data.forward();
        Ok(Self { data, slots })
    }

    /// The MuJoCo model (for rendering).
    pub fn model(&self) -> &MjModel {
        self.data.model()
    }

    /// The MuJoCo state (for rendering).
    pub fn data_mut(&mut self) -> &mut MjData<Arc<MjModel>> {
        &mut self.data
    }

    /// Physics step, seconds.
    pub fn timestep_s(&self) -> f64 {
        self.data.model().opt().timestep
    }

    /// Simulated time, seconds.
    pub fn time_s(&self) -> f64 {
        self.data.ffi().time
    }

    /// Joint angle of `axis`, radians.
    pub fn angle_rad(&self, axis: Axis) -> f64 {
        self.data.qpos()[self.slots.qpos[axis as usize]]
    }

    /// Joint velocity of `axis`, radians per second.
    pub fn velocity_rad_s(&self, axis: Axis) -> f64 {
        self.data.qvel()[self.slots.qvel[axis as usize]]
    }

    /// Places the head at these angles, at rest (pitch, yaw, roll, radians).
    pub fn place(&mut self, angles_rad: [f64; 3]) {
        for (i, a) in angles_rad.into_iter().enumerate() {
            self.data.qpos_mut()[self.slots.qpos[i]] = a;
            self.data.qvel_mut()[self.slots.qvel[i]] = 0.0;
        }
        self.data.forward();
    }

    /// One physics step with these motor torques (pitch, yaw, roll, N·m).
    pub fn step(&mut self, torque_nm: [f64; 3]) {
        for (i, t) in torque_nm.into_iter().enumerate() {
            self.data.ctrl_mut()[self.slots.ctrl[i]] = t;
        }
        self.data.step();
    }
}
