//! The binary's subcommands that are more than a call into the library (the library itself
//! is `simpl`; these modules belong to the `simpl` executable only).

pub mod data;
