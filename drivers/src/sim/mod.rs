//! Mock devices and the plant physics they share with the digital twin.

pub mod catch_up;
pub mod mrj4;
pub mod odrive;
pub mod physics;
