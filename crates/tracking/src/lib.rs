//! The in-plume tracking task's shared definitions (DESIGN §3), in one place so that what the
//! nodes fly and what the simulator trains and scores on cannot drift apart:
//!
//! - [`segment`]: the smoke segment of a mask, its centroid (one convention: the mean of pixel
//!   centres, normalised to the image) and the image errors eh, ev. Used by perception
//!   (`smoke/segment` from the chosen instance) and the simulator's tracking environment (the
//!   largest region of the ground-truth mask).
//! - [`drl`]: the 7 discrete actions (numbered as `plume_msgs/ControllerAction`), the body
//!   velocity of each and the paper's reward. Used by the simulator's tracking environment and the
//!   DRL controller.
//! - [`observation`]: the policy's input — a mask reduced to the policy's side by area averaging,
//!   and the stack of the last few. Used by the tracking environment and the DRL controller.
//!
//! No DDS, no I/O: plain functions, tested here.

pub mod drl;
pub mod observation;
pub mod segment;
