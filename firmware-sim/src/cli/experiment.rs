//! `stencil-sim experiment`.

/// Arguments of `stencil-sim experiment`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Remaining arguments (until this subcommand is built).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    pub rest: Vec<String>,
}

pub fn main(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("stencil-sim experiment is not built yet")
}
