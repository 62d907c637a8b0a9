//! ODrive protocols: CAN Simple ([`can`]) and the ASCII line protocol ([`ascii`]); what both
//! share: the error words of an axis ([`errors`]) and configuration values ([`config`]).

pub mod ascii;
pub mod can;
pub mod config;
pub mod errors;
