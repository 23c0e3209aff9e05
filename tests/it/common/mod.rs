//! Helpers shared by the tests of the `mechgen` binary.
#![allow(dead_code)]

pub mod cli;
