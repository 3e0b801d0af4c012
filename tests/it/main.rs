//! Integration tests of the root package: they start the real binaries.
//! One test target, modules per area (`docs/style.md` 11).

mod cli;
mod experiment;
mod faults;
#[cfg(feature = "hosts")]
mod hosts;
mod methods;
mod protocol;
mod runtime;
mod util;
mod viewer;
