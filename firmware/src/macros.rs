//! One logging macro, routed to `defmt` when the `defmt` feature is on and
//! to nothing otherwise (as smoltcp's `net_log!`). Only a board binary links
//! a defmt transport.

#[cfg(feature = "defmt")]
macro_rules! core_log {
    (trace, $($arg:expr),*) => { defmt::trace!($($arg),*) };
    (debug, $($arg:expr),*) => { defmt::debug!($($arg),*) };
    (info, $($arg:expr),*) => { defmt::info!($($arg),*) };
    (warn, $($arg:expr),*) => { defmt::warn!($($arg),*) };
}

#[cfg(not(feature = "defmt"))]
macro_rules! core_log {
    ($level:ident, $fmt:expr $(, $arg:expr)*) => {{
        let _ = $fmt;
        $( let _ = &$arg; )*
    }};
}

pub(crate) use core_log;
