//! # cosync-core
//!
//! The pure part of cosync: the paper's models ([`models`]), graph math ([`graph`]), the
//! integration method as data ([`method`]: Butcher tableaux), the one stage clock of the lock-step
//! protocol ([`clock`]), the topology format ([`topology`]), the participant elements and their
//! lock-step schedule ([`element`], [`network`], [`schedule`]), the paper's hypotheses
//! ([`theory`]), the record layout ([`record`]) and the in-process reference run
//! ([`reference`]). It depends on neither iceoryx2 nor rustix and has no `unsafe`: the layers
//! are visible in `cargo tree -p cosync-core`, not only in ARCHITECTURE.md.

#![forbid(unsafe_code)]

pub mod blocks;
pub mod checkpoint;
pub mod clock;
pub mod edges;
pub mod element;
pub mod event;
pub mod exit;
pub(crate) mod exosystems;
pub mod graph;
pub mod method;
pub mod models;
pub mod network;
pub mod plants;
pub mod record;
pub mod reference;
mod reference_adaptive;
mod reference_stage;
pub mod schedule;
pub mod stage_timeout;
pub mod step_control;
pub mod theory;
pub mod topology;
