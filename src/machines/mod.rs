//! The timing state machines. Each sees decoded values only, takes `now` from its caller and
//! says when it next needs a call (`poll_at`).
//!
//! # Guarantees
//!
//! Nothing here panics: all arithmetic is saturating, wrapping or range-checked by the types.

mod battery;
mod blink;
mod bus_watch;
mod cannon;
mod link;
mod motion;
mod supervisor;

pub use battery::{BatteryEvent, BatteryMonitor, TRIP_MS as BATTERY_TRIP_MS};
pub use blink::Blinker;
pub use bus_watch::BusWatch;
pub use cannon::{Cannon, CannonState, FireError};
pub use link::LinkWatch;
pub use motion::Motion;
pub use supervisor::Supervisor;
