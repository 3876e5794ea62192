//! PSD options shared by every command that takes a size distribution.

use anyhow::Context;
use cempack::psd::{Psd, PsdModel, PsdModelName};
use clap::Args;
use std::path::PathBuf;

/// Where the size distribution comes from.
#[derive(Debug, Clone, Default, Args, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct PsdArgs {
    /// PSD table file (VCCTL two-column or a CSV/TSV lab export, see formats/psd-table.md),
    /// or the name of a built-in one: cement140, cement141, cement152.
    #[arg(long, value_name = "FILE|NAME", conflicts_with = "psd_model")]
    pub psd: Option<String>,
    /// A parametric PSD model instead of a table.
    #[arg(long, value_enum)]
    pub psd_model: Option<PsdModelName>,
    /// Diameter in um for --psd-model mono.
    #[arg(long, value_name = "UM")]
    pub diameter_um: Option<f64>,
    /// Median diameter (by volume) in um for --psd-model lognormal.
    #[arg(long, value_name = "UM")]
    pub median_um: Option<f64>,
    /// Standard deviation of ln(diameter) for --psd-model lognormal.
    #[arg(long)]
    pub sigma: Option<f64>,
    /// Characteristic diameter in um (63.2 % passing) for --psd-model rosin-rammler.
    #[arg(long, value_name = "UM")]
    pub x0_um: Option<f64>,
    /// Spread exponent for --psd-model rosin-rammler.
    #[arg(long)]
    pub n: Option<f64>,
}

impl PsdArgs {
    /// True when no PSD option was given.
    pub fn is_empty(&self) -> bool {
        self.psd.is_none() && self.psd_model.is_none()
    }

    /// A human-readable label for summaries.
    pub fn label(&self) -> String {
        match (&self.psd, self.psd_model) {
            (Some(p), _) => p.clone(),
            (None, Some(m)) => format!("{m:?}").to_lowercase(),
            _ => "cement140".into(),
        }
    }

    /// Resolve to a PSD (`default` when nothing was given). `base` resolves relative
    /// paths (a config file's folder).
    pub fn resolve(
        &self,
        step_um: f64,
        max_um: f64,
        default: &str,
        base: Option<&std::path::Path>,
    ) -> anyhow::Result<Psd> {
        let need = |v: Option<f64>, flag: &str, model: &str| {
            v.with_context(|| format!("--psd-model {model} needs --{flag}"))
        };
        let model = match self.psd_model {
            None => {
                let name = self.psd.as_deref().unwrap_or(default);
                if let Some(p) = cempack::psd::builtin(name) {
                    return Ok(p);
                }
                let mut path = PathBuf::from(name);
                if let (Some(b), true) = (base, path.is_relative()) {
                    if b.join(&path).exists() {
                        path = b.join(path);
                    }
                }
                return Ok(cempack::io::psd_table::read_file(&path)?);
            }
            Some(PsdModelName::Mono) => PsdModel::Mono {
                diameter_um: need(self.diameter_um, "diameter-um", "mono")?,
            },
            Some(PsdModelName::Lognormal) => PsdModel::LogNormal {
                median_um: need(self.median_um, "median-um", "lognormal")?,
                sigma: need(self.sigma, "sigma", "lognormal")?,
            },
            Some(PsdModelName::RosinRammler) => PsdModel::RosinRammler {
                x0_um: need(self.x0_um, "x0-um", "rosin-rammler")?,
                n: need(self.n, "n", "rosin-rammler")?,
            },
        };
        Ok(model.to_psd(step_um, max_um)?)
    }
}
