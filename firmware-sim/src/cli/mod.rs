//! Command-line shells of `stencil-sim`: one module per subcommand.

pub mod campaign;
pub mod demo;
pub mod dns;
pub mod experiment;
pub mod json_physics;
pub mod merge;
pub mod px4_hil;
pub mod regime;
pub mod run;

/// `--autopilot px4|ardupilot`: the library's [`Flavour`](crate::autopilot::Flavour) on the
/// command line (clap stays in the shell).
impl clap::ValueEnum for crate::autopilot::Flavour {
    fn value_variants<'a>() -> &'a [Self] {
        &Self::ALL
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(self.name()))
    }
}

/// Prints the bound endpoints of a firmware backend (`json-physics`, `px4-hil`) as one JSON
/// line, `{"endpoints": [{"instance": i, "addr": …}, …]}`, and flushes it at once: the scripts
/// and tests that start the backend read it to know where to point each firmware instance.
pub fn print_endpoints(addrs: &[std::net::SocketAddr]) {
    use std::io::Write;
    let eps: Vec<_> =
        addrs.iter().enumerate().map(|(i, a)| serde_json::json!({ "instance": i, "addr": a.to_string() })).collect();
    println!("{}", serde_json::json!({ "endpoints": eps }));
    let _ = std::io::stdout().flush();
}
