//! The one runner on both clocks.

mod real_time;
mod real_time_ascii;
mod sim_time;
mod sim_time_ascii;
