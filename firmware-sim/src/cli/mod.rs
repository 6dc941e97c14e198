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

/// A malformed command-line value (`NAME=VALUE`, `AXIS=v1,v2,…`): clap prints it under the flag.
#[derive(Debug, thiserror::Error)]
pub enum ArgError {
    #[error("{0:?}: expected {1}")]
    Shape(String, &'static str),
    #[error("{0:?}: {1}")]
    Number(String, std::num::ParseFloatError),
    #[error("{0:?}: a name and finite values are needed")]
    NotFinite(String),
    #[error("{0:?}: axes are {1}")]
    UnknownAxis(String, String),
}

/// A number of a command-line value.
pub fn number(v: &str) -> Result<f64, ArgError> {
    v.trim().parse().map_err(|e| ArgError::Number(v.to_string(), e))
}

/// `N` comma-separated finite numbers, `a,b[,c…]` (`--wind`, `--home`); negative ones too.
pub fn numbers<const N: usize>(s: &str) -> Result<[f64; N], ArgError> {
    let v = s.split(',').map(number).collect::<Result<Vec<_>, _>>()?;
    let shape = if N == 2 { "2 numbers a,b" } else { "3 numbers a,b,c" };
    let v: [f64; N] = v.try_into().map_err(|_| ArgError::Shape(s.to_string(), shape))?;
    if v.iter().any(|x| !x.is_finite()) {
        return Err(ArgError::NotFinite(s.to_string()));
    }
    Ok(v)
}

/// `NAME=VALUE` with a name and a finite value (`--param`, `--rate`).
pub fn name_value(s: &str) -> Result<(String, f64), ArgError> {
    let (name, value) = s.split_once('=').ok_or_else(|| ArgError::Shape(s.to_string(), "NAME=VALUE"))?;
    let v = number(value)?;
    if name.trim().is_empty() || !v.is_finite() {
        return Err(ArgError::NotFinite(s.to_string()));
    }
    Ok((name.trim().to_string(), v))
}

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
