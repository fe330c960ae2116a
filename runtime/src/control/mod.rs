//! The control loops, one module per loop, and [`cascade`], which chains them:
//! position -> attitude -> angular rate -> allocation -> motor map.

pub mod api;
pub mod attitude;
pub mod backstepping;
pub mod cascade;
pub mod drag;
pub mod euler_pid;
pub mod fuzzy;
pub mod lqr;
pub mod motor;
pub mod observer;
pub mod planned_stop;
pub mod position;
pub mod rate;
pub mod rotation;
pub mod transition;
