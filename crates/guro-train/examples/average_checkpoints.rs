//! Averages the weights of several Decision Transformer checkpoints of one run into a new
//! checkpoint (stochastic weight averaging after the fact), which `guro eval` reads like any
//! other:
//!
//! ```text
//! cargo run --release -p guro-train --example average_checkpoints -- OUT.ckpt RUN/checkpoints/iter-000018/model.ckpt RUN/checkpoints/iter-000015/model.ckpt ...
//! guro eval --checkpoint OUT.ckpt --task incline --seed 100 --episodes 5
//! ```
//!
//! The first input is the base: the output carries its configuration, normaliser and metadata
//! (return-to-go target, iteration), and the others are averaged into it oldest first (give
//! them oldest first) with [`guro_optim::params::mean_weights`], the same arithmetic as
//! training with `[extensions] weight_average`. So averaging `iter-K/model.ckpt` (first) with
//! the `snapshot-*.ckpt` of the N − 1 evaluations before K, from the same folder, reproduces
//! that run's `average.ckpt` byte for byte. From the `model.ckpt` files of a run trained
//! without averaging it gives the same weights that run would have averaged.

use std::path::PathBuf;

use burn::tensor::Device;

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let [out, base, earlier @ ..] = args.as_slice() else {
        return Err("usage: average_checkpoints OUT.ckpt BASE.ckpt [EARLIER.ckpt ...]".into());
    };
    let device = Device::flex();
    let (current, meta) = guro_dt::checkpoint::load(base, &device)?;
    let mut models = Vec::with_capacity(earlier.len());
    for path in earlier {
        let (model, m) = guro_dt::checkpoint::load(path, &device)?;
        if m.config != meta.config {
            return Err(
                format!("'{}' has another model configuration than '{}'", path.display(), base.display()).into()
            );
        }
        models.push(model);
    }
    let refs: Vec<_> = models.iter().collect();
    let mean = guro_optim::params::mean_weights(current, &refs);
    guro_dt::checkpoint::save(out, &mean, &meta)?;
    eprintln!("wrote '{}': the mean of {} checkpoints", out.display(), 1 + earlier.len());
    Ok(())
}
