//! Profiles (`ci`, `quick`, `paper`) and the loading of `experiments/<name>.toml`.
//!
//! Every experiment has one config file with exactly these top-level tables:
//!
//! ```toml
//! [ci]            # seconds to a minute: tests and goldens
//! n_series = 2
//! [quick]         # the default: the paper's qualitative result on 2 cores in <= 30 min
//! n_series = 8
//! [paper]         # the paper's sizes
//! n_series = 64
//! [paper_values]  # what the paper reports, to compare against
//! alpha = -0.96
//! ```
//!
//! The chosen profile's table is deserialised into the experiment's own parameter struct, which
//! must carry `#[serde(deny_unknown_fields)]` (checked: a struct that would silently accept an
//! unknown key is refused with [`ExperimentError::Usage`]). Errors name the file, the profile, the
//! field and what is allowed, e.g. `config experiments/fig10.toml, profile [ci], field
//! `n_stepz`: unknown field `n_stepz`, expected one of `n_steps`, `t_feed` (line 3, column 1)`.
//! An unknown top-level table is an error too, so a typo such as `[quik]` cannot go unnoticed.
//!
//! For the manifest, the profile table is also kept as canonical TOML text (`[ci]` header, keys
//! sorted, comments and layout dropped) with its SHA-256: editing a comment leaves the hash alone,
//! changing a value changes it. The whole file's SHA-256 is kept as well.

use std::fmt;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::de::{DeserializeOwned, IgnoredAny, MapAccess, Visitor};
use serde::{Deserialize, Serialize};

use super::atomic::sha256_hex;
use super::error::{ExperimentError, Result};

/// The size of a run. Every experiment has all three in its config file.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    Default,
    Serialize,
    Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum Profile {
    /// Seconds to a minute; used by tests and goldens.
    Ci,
    /// The default: the paper's qualitative result on 2 cores in at most 30 minutes.
    #[default]
    Quick,
    /// The least computation that decides each claim quick leaves undecided, run on a 2-core
    /// machine over several sittings; only experiments with such a claim have a `[decide]`
    /// table.
    Decide,
    /// The paper's own sizes.
    Paper,
}

impl Profile {
    /// All profiles, smallest first.
    pub const ALL: [Profile; 4] = [Profile::Ci, Profile::Quick, Profile::Decide, Profile::Paper];

    /// Whether task caches are kept gzip-compressed (`tasks/*.csv.gz`): for every profile whose
    /// series are committed (quick, decide) or moved between machines (paper); ci's stay plain,
    /// for the goldens and for reading by eye.
    pub fn compresses_tasks(self) -> bool {
        self != Profile::Ci
    }

    /// Whether every experiment config must have this profile's table (`[decide]` is optional).
    pub fn required(self) -> bool {
        self != Profile::Decide
    }

    /// The lowercase name used in files, directories and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Profile::Ci => "ci",
            Profile::Quick => "quick",
            Profile::Decide => "decide",
            Profile::Paper => "paper",
        }
    }
}

impl fmt::Display for Profile {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Profile {
    type Err = ExperimentError;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "ci" => Ok(Profile::Ci),
            "quick" => Ok(Profile::Quick),
            "decide" => Ok(Profile::Decide),
            "paper" => Ok(Profile::Paper),
            other => Err(ExperimentError::Usage(format!(
                "unknown profile `{other}`; allowed: ci, quick, decide, paper"
            ))),
        }
    }
}

/// The top-level tables a config file may have.
pub const TOP_LEVEL_TABLES: [&str; 5] = ["ci", "quick", "decide", "paper", "paper_values"];

/// Where experiment configs live: `$SANDPILE_EXPERIMENTS_DIR` if set and non-empty, else
/// `<crate dir>/experiments` (the crate dir fixed at compile time by `CARGO_MANIFEST_DIR`) if that
/// directory exists, else `./experiments`.
pub fn experiments_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("SANDPILE_EXPERIMENTS_DIR") {
        if !d.is_empty() {
            return PathBuf::from(d);
        }
    }
    let compiled = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments");
    if compiled.is_dir() {
        compiled
    } else {
        PathBuf::from("experiments")
    }
}

/// The config file of `experiment` in `dir`: `<dir>/<experiment>.toml`.
pub fn config_path(dir: &Path, experiment: &str) -> PathBuf {
    dir.join(format!("{experiment}.toml"))
}

/// One profile of one experiment's config file, loaded and checked.
#[derive(Debug, Clone)]
pub struct ExperimentConfig {
    /// The file it came from.
    pub file: PathBuf,
    /// The chosen profile.
    pub profile: Profile,
    /// The whole file's text.
    pub file_text: String,
    /// SHA-256 of the whole file.
    pub file_sha256: String,
    /// The profile's table.
    pub profile_table: toml::Table,
    /// The profile's table as canonical TOML (`[ci]` header, keys sorted, no comments).
    pub profile_text: String,
    /// SHA-256 of `profile_text`.
    pub profile_sha256: String,
    /// The `[paper_values]` table (empty if the file has none).
    pub paper_values: toml::Table,
}

impl ExperimentConfig {
    /// Loads `file`, a config of `experiment` (e.g. a user's edited copy, `sandpile run
    /// --config`), and selects `profile`.
    pub fn load_file(file: &Path, experiment: &str, profile: Profile) -> Result<Self> {
        let text = std::fs::read_to_string(file).map_err(|e| ExperimentError::Config {
            file: file.to_path_buf(),
            profile: profile.to_string(),
            field: "-".into(),
            message: format!(
                "cannot read the config file given with --config ({e}); start from a copy of \
                 experiments/{experiment}.toml"
            ),
        })?;
        Self::from_text(file.to_path_buf(), text, profile)
    }

    /// Loads `<dir>/<experiment>.toml` and selects `profile`.
    pub fn load(dir: &Path, experiment: &str, profile: Profile) -> Result<Self> {
        let file = config_path(dir, experiment);
        let text = std::fs::read_to_string(&file).map_err(|e| ExperimentError::Config {
            file: file.clone(),
            profile: profile.to_string(),
            field: "-".into(),
            message: format!(
                "cannot read the config file ({e}); every experiment needs \
                 experiments/{experiment}.toml with [ci], [quick], [paper] and [paper_values] \
                 tables (set SANDPILE_EXPERIMENTS_DIR to look elsewhere)"
            ),
        })?;
        Self::from_text(file, text, profile)
    }

    /// Checks and selects `profile` from config text; `file` is used in error messages.
    pub fn from_text(file: PathBuf, text: String, profile: Profile) -> Result<Self> {
        let cfg_err = |prof: &str, field: &str, message: String| ExperimentError::Config {
            file: file.clone(),
            profile: prof.to_string(),
            field: field.to_string(),
            message,
        };
        let doc: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            cfg_err(
                "-",
                &field_at_span(&text, e.span()).unwrap_or_else(|| "-".into()),
                format!(
                    "not valid TOML: {}{}",
                    e.message().trim(),
                    position(&text, e.span())
                ),
            )
        })?;
        for (key, value) in &doc {
            if !TOP_LEVEL_TABLES.contains(&key.as_str()) {
                return Err(cfg_err(
                    key,
                    key,
                    format!(
                        "unknown top-level key `{key}`; allowed tables: [ci], [quick], [decide], \
                         [paper], [paper_values]"
                    ),
                ));
            }
            if !value.is_table() {
                return Err(cfg_err(
                    key,
                    key,
                    format!(
                        "`{key}` must be a table ([{key}]), found a {}",
                        value.type_str()
                    ),
                ));
            }
        }
        let name = profile.as_str();
        let profile_table = match doc.get(name) {
            Some(toml::Value::Table(t)) => t.clone(),
            _ => {
                let present: Vec<String> = Profile::ALL
                    .iter()
                    .filter(|p| doc.contains_key(p.as_str()))
                    .map(|p| format!("[{p}]"))
                    .collect();
                return Err(cfg_err(
                    name,
                    "-",
                    format!(
                        "the file has no [{name}] table (it has: {}); every experiment config \
                         needs [ci], [quick] and [paper], and [decide] where quick leaves a claim \
                         undecided",
                        if present.is_empty() {
                            "none".to_string()
                        } else {
                            present.join(", ")
                        }
                    ),
                ));
            }
        };
        let paper_values = match doc.get("paper_values") {
            Some(toml::Value::Table(t)) => t.clone(),
            _ => toml::Table::new(),
        };
        let mut wrapper = toml::Table::new();
        wrapper.insert(name.to_string(), toml::Value::Table(profile_table.clone()));
        let profile_text = toml::to_string(&wrapper).map_err(|e| ExperimentError::Serde {
            action: "serialise",
            what: format!("profile [{name}] of {}", file.display()),
            message: e.to_string(),
        })?;
        Ok(ExperimentConfig {
            file_sha256: sha256_hex(text.as_bytes()),
            profile_sha256: sha256_hex(profile_text.as_bytes()),
            file,
            profile,
            file_text: text,
            profile_table,
            profile_text,
            paper_values,
        })
    }

    /// The profile's table deserialised into `P`, which must reject unknown fields
    /// (`#[serde(deny_unknown_fields)]`). Errors name file, profile, field and what is allowed.
    pub fn params<P: DeserializeOwned>(&self) -> Result<P> {
        let name = self.profile.as_str();
        let de = toml::Deserializer::new(&self.file_text);
        let picked = serde::Deserializer::deserialize_map(
            de,
            PickTable::<P> {
                key: name,
                _p: PhantomData,
            },
        );
        let value = match picked {
            Ok(Some(v)) => v,
            Ok(None) => {
                return Err(ExperimentError::Config {
                    file: self.file.clone(),
                    profile: name.into(),
                    field: "-".into(),
                    message: format!("the file has no [{name}] table"),
                })
            }
            Err(e) => return Err(self.deser_error(name, &e)),
        };
        // Probe: a struct that accepts an unknown key would let typos pass silently.
        let mut probe = self.profile_table.clone();
        probe.insert(
            "__sandpile_unknown_key_probe__".into(),
            toml::Value::Integer(0),
        );
        if toml::Value::Table(probe).try_into::<P>().is_ok() {
            return Err(ExperimentError::Usage(format!(
                "the parameter type `{}` for {} accepts unknown keys; add \
                 #[serde(deny_unknown_fields)] to it so typos in [{name}] are caught",
                std::any::type_name::<P>(),
                self.file.display()
            )));
        }
        Ok(value)
    }

    /// The `[paper_values]` table deserialised into `V` (errors as for [`Self::params`]).
    pub fn paper_values_as<V: DeserializeOwned>(&self) -> Result<V> {
        let de = toml::Deserializer::new(&self.file_text);
        match serde::Deserializer::deserialize_map(
            de,
            PickTable::<V> {
                key: "paper_values",
                _p: PhantomData,
            },
        ) {
            Ok(Some(v)) => Ok(v),
            Ok(None) => toml::Value::Table(toml::Table::new())
                .try_into::<V>()
                .map_err(|e| self.deser_error("paper_values", &e)),
            Err(e) => Err(self.deser_error("paper_values", &e)),
        }
    }

    fn deser_error(&self, table: &str, e: &toml::de::Error) -> ExperimentError {
        let msg = e.message().trim().to_string();
        let field = backticked_after(&msg, "unknown field `")
            .or_else(|| backticked_after(&msg, "missing field `"))
            .or_else(|| field_at_span(&self.file_text, e.span()))
            .unwrap_or_else(|| "-".into());
        let hint = if msg.starts_with("missing field") {
            format!("; [{table}] must set it")
        } else {
            String::new()
        };
        ExperimentError::Config {
            file: self.file.clone(),
            profile: table.to_string(),
            field,
            message: format!("{msg}{hint}{}", position(&self.file_text, e.span())),
        }
    }
}

/// Checks that every profile of `<dir>/<experiment>.toml` deserialises into `P` (for a test that
/// all configs are well formed). Returns the parameter values of the profiles the file has,
/// smallest profile first ([ci], [quick], [decide] if present, [paper]).
pub fn check_all_profiles<P: DeserializeOwned>(dir: &Path, experiment: &str) -> Result<Vec<P>> {
    let has_decide = has_profile(dir, experiment, Profile::Decide);
    Profile::ALL
        .iter()
        .filter(|p| p.required() || has_decide)
        .map(|&p| ExperimentConfig::load(dir, experiment, p)?.params::<P>())
        .collect()
}

/// Whether `<dir>/<experiment>.toml` has a `[profile]` table (false if it cannot be read).
pub fn has_profile(dir: &Path, experiment: &str, profile: Profile) -> bool {
    std::fs::read_to_string(config_path(dir, experiment))
        .ok()
        .and_then(|t| t.parse::<toml::Table>().ok())
        .is_some_and(|t| t.contains_key(profile.as_str()))
}

/// A map visitor that deserialises only the value under `key` and skips the others, so errors
/// keep their spans into the original file.
struct PickTable<'k, P> {
    key: &'k str,
    _p: PhantomData<P>,
}

impl<'de, P: Deserialize<'de>> Visitor<'de> for PickTable<'_, P> {
    type Value = Option<P>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "a TOML document with a [{}] table", self.key)
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Option<P>, A::Error> {
        let mut out = None;
        while let Some(k) = map.next_key::<String>()? {
            if k == self.key {
                out = Some(map.next_value::<P>()?);
            } else {
                map.next_value::<IgnoredAny>()?;
            }
        }
        Ok(out)
    }
}

fn backticked_after(msg: &str, prefix: &str) -> Option<String> {
    let start = msg.find(prefix)? + prefix.len();
    let len = msg[start..].find('`')?;
    Some(msg[start..start + len].to_string())
}

/// The key on the line where `span` starts, if that line is `key = value`.
fn field_at_span(text: &str, span: Option<std::ops::Range<usize>>) -> Option<String> {
    let start = span?.start.min(text.len());
    let line_start = text[..start].rfind('\n').map_or(0, |p| p + 1);
    let line_end = text[start..].find('\n').map_or(text.len(), |p| start + p);
    let line = &text[line_start..line_end];
    let (key, _) = line.split_once('=')?;
    let key = key.trim().trim_matches('"').trim();
    if key.is_empty() || key.starts_with('[') || key.starts_with('#') {
        None
    } else {
        Some(key.to_string())
    }
}

/// ` (line L, column C)` for a span, or nothing.
fn position(text: &str, span: Option<std::ops::Range<usize>>) -> String {
    let Some(span) = span else {
        return String::new();
    };
    let start = span.start.min(text.len());
    let before = &text[..start];
    let line = before.matches('\n').count() + 1;
    let col = start - before.rfind('\n').map_or(0, |p| p + 1) + 1;
    format!(" (line {line}, column {col})")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Params {
        /// Number of series. Default: none (required). Unit: 1.
        n_series: usize,
        /// Feed period. Default: 2. Unit: sqrt(d/g).
        #[serde(default = "two")]
        t_feed: f64,
    }
    fn two() -> f64 {
        2.0
    }

    #[derive(Debug, Deserialize)]
    struct Lenient {
        #[allow(dead_code)]
        n_series: usize,
    }

    const GOOD: &str = "\
# comment
[ci]
n_series = 2

[quick]
n_series = 8
t_feed = 80.0

[paper]
n_series = 64

[paper_values]
alpha = -0.96
lifetime = \"about 3 to 4\"
";

    fn load(text: &str, p: Profile) -> Result<ExperimentConfig> {
        ExperimentConfig::from_text("experiments/demo.toml".into(), text.into(), p)
    }

    #[test]
    fn profile_parse_display() {
        for p in Profile::ALL {
            assert_eq!(p.to_string().parse::<Profile>().unwrap(), p);
        }
        assert_eq!("QUICK".parse::<Profile>().unwrap(), Profile::Quick);
        let e = "fast".parse::<Profile>().unwrap_err().to_string();
        assert!(
            e.contains("fast") && e.contains("ci, quick, decide, paper"),
            "{e}"
        );
        assert_eq!(Profile::default(), Profile::Quick);
    }

    #[test]
    fn loads_each_profile_with_defaults() {
        let ci = load(GOOD, Profile::Ci).unwrap();
        assert_eq!(
            ci.params::<Params>().unwrap(),
            Params {
                n_series: 2,
                t_feed: 2.0
            }
        );
        let quick = load(GOOD, Profile::Quick).unwrap();
        assert_eq!(quick.params::<Params>().unwrap().t_feed, 80.0);
        assert_eq!(ci.paper_values["alpha"].as_float(), Some(-0.96));
        assert_eq!(ci.profile_text, "[ci]\nn_series = 2\n");
        assert_eq!(ci.profile_sha256, sha256_hex(ci.profile_text.as_bytes()));
        assert_ne!(ci.profile_sha256, quick.profile_sha256);
    }

    #[test]
    fn comment_changes_keep_profile_hash() {
        let a = load(GOOD, Profile::Ci).unwrap();
        let b = load(&GOOD.replace("# comment", "# another comment"), Profile::Ci).unwrap();
        assert_eq!(a.profile_sha256, b.profile_sha256);
        assert_ne!(a.file_sha256, b.file_sha256);
    }

    fn config_err(e: ExperimentError) -> (String, String, String) {
        match e {
            ExperimentError::Config {
                profile,
                field,
                message,
                file,
            } => {
                assert_eq!(file, PathBuf::from("experiments/demo.toml"));
                (profile, field, message)
            }
            other => panic!("expected a config error, got {other}"),
        }
    }

    #[test]
    fn unknown_key_names_field_and_allowed() {
        let text = GOOD.replace("n_series = 2\n", "n_series = 2\nn_seires = 3\n");
        let cfg = load(&text, Profile::Ci).unwrap();
        let (profile, field, message) = config_err(cfg.params::<Params>().unwrap_err());
        assert_eq!(profile, "ci");
        assert_eq!(field, "n_seires");
        assert!(
            message.contains("n_series") && message.contains("t_feed"),
            "{message}"
        );
        assert!(message.contains("line 4"), "{message}");
        // The other profiles are unaffected.
        assert!(load(&text, Profile::Quick)
            .unwrap()
            .params::<Params>()
            .is_ok());
    }

    #[test]
    fn wrong_type_names_field() {
        let text = GOOD.replace("t_feed = 80.0", "t_feed = \"fast\"");
        let cfg = load(&text, Profile::Quick).unwrap();
        let (profile, field, message) = config_err(cfg.params::<Params>().unwrap_err());
        assert_eq!((profile.as_str(), field.as_str()), ("quick", "t_feed"));
        assert!(
            message.contains("invalid type") && message.contains("f64"),
            "{message}"
        );
    }

    #[test]
    fn missing_field_and_missing_profile() {
        let text = GOOD.replace("[paper]\nn_series = 64\n", "[paper]\n");
        let cfg = load(&text, Profile::Paper).unwrap();
        let (_, field, message) = config_err(cfg.params::<Params>().unwrap_err());
        assert_eq!(field, "n_series");
        assert!(message.contains("missing"), "{message}");

        let text = GOOD.replace("[quick]\nn_series = 8\nt_feed = 80.0\n", "");
        let (profile, _, message) = config_err(load(&text, Profile::Quick).unwrap_err());
        assert_eq!(profile, "quick");
        assert!(
            message.contains("no [quick]") && message.contains("[ci], [paper]"),
            "{message}"
        );
    }

    #[test]
    fn unknown_top_level_and_syntax_errors() {
        let text = format!("{GOOD}\n[quik]\nn_series = 1\n");
        let (profile, field, message) = config_err(load(&text, Profile::Ci).unwrap_err());
        assert_eq!((profile.as_str(), field.as_str()), ("quik", "quik"));
        assert!(message.contains("[paper_values]"), "{message}");

        let (_, _, message) = config_err(load("[ci]\nn_series = = 2\n", Profile::Ci).unwrap_err());
        assert!(message.contains("line 2"), "{message}");

        let (_, field, message) = config_err(load("ci = 3\n", Profile::Ci).unwrap_err());
        assert_eq!(field, "ci");
        assert!(message.contains("must be a table"), "{message}");
    }

    #[test]
    fn lenient_param_struct_is_refused() {
        let cfg = load(GOOD, Profile::Ci).unwrap();
        let e = cfg.params::<Lenient>().unwrap_err().to_string();
        assert!(e.contains("deny_unknown_fields"), "{e}");
    }

    #[test]
    fn paper_values_typed() {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Pv {
            alpha: f64,
            lifetime: String,
        }
        let cfg = load(GOOD, Profile::Ci).unwrap();
        let pv: Pv = cfg.paper_values_as().unwrap();
        assert_eq!(pv.alpha, -0.96);
        assert_eq!(pv.lifetime, "about 3 to 4");
    }

    #[test]
    fn missing_file_names_path() {
        let dir = std::env::temp_dir().join("sandpile-no-such-experiments-dir");
        let e = ExperimentConfig::load(&dir, "nothing", Profile::Ci)
            .unwrap_err()
            .to_string();
        assert!(e.contains("nothing.toml") && e.contains("[ci]"), "{e}");
    }
}
