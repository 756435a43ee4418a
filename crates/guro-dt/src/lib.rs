//! # guro-dt — the Decision Transformer of GuRO
//!
//! A GPT over (return-to-go, state, action) tokens with a diagonal Gaussian action head
//! (DESIGN §8), on burn 0.22; the code has no backend type parameter, so the same model runs on
//! the CPU backend `flex` or, by choosing another [`burn::tensor::Device`], on CUDA or wgpu.
//!
//! - [`DecisionTransformerConfig`] / [`DecisionTransformer`]: the model.
//! - [`GaussianPolicy`]: log-probability, entropy, KL and sampling in closed form;
//!   [`SquashedGaussian`]: its tanh-squashed form (Online-DT's policy).
//! - [`Trajectory`], [`returns_to_go`], [`sample_windows`]: training batches.
//! - [`Actor`]: a rolling context for acting online.
//! - [`checkpoint`]: atomic save/load (weights, config, normalisation) and safetensors export.
#![warn(missing_docs)]

mod actor;
mod batch;
pub mod checkpoint;
mod config;
mod gaussian;
mod model;

pub use actor::Actor;
pub use batch::{Trajectory, returns_to_go, sample_trajectory_index, sample_windows, windows_at};
pub use checkpoint::{CheckpointError, CheckpointMeta, ObsNormalizer};
pub use config::DecisionTransformerConfig;
pub use gaussian::{GaussianPolicy, SQUASH_EDGE, SquashedGaussian};
pub use model::{Block, DecisionTransformer, Window};
