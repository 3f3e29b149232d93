//! `verify`: both engines against analytic answers, as a table or JSON; exit 1 if any fails.

use clap::builder::PossibleValuesParser;
use miette::IntoDiagnostic;
use std::process::ExitCode;

/// `verify`'s arguments.
#[derive(Debug, clap::Args)]
pub struct VerifyArgs {
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Groups to run (default: all), e.g. `--only hertz,rapier-rest`.
    #[arg(long, value_delimiter = ',', value_parser = PossibleValuesParser::new(hopper_dem::verify::GROUPS))]
    pub only: Vec<String>,
}

/// `verify`.
pub fn cmd(a: VerifyArgs) -> miette::Result<ExitCode> {
    // A case whose run fails becomes a failed check with its reason (verify::checked);
    // the default hook would also print it as a panic.
    std::panic::set_hook(Box::new(|_| {}));
    let checks = if a.only.is_empty() {
        hopper_dem::verify::suite()
    } else {
        a.only.iter().flat_map(|g| hopper_dem::verify::group_checked(g)).collect()
    };
    let _ = std::panic::take_hook();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&checks).into_diagnostic()?);
    } else {
        hopper_dem::verify::print_table(&checks);
    }
    Ok(if checks.iter().all(|c| c.pass) { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}
