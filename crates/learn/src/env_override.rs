//! Evaluation under changed environment settings (`pglqmix eval --env TOML`): a TOML fragment of
//! [`EnvConfig`] fields, e.g. `parked_as_obstacles = true` or `max_steps = 400` or
//! `[prior]\nreplan_off_path = false`, replaces those fields of the configuration a checkpoint
//! was trained with. Tables merge field by field; unknown fields are errors that name them (the
//! config structs deny unknown fields); the result is validated like any configuration. A
//! change of the observation layout is refused later, by the evaluation's shape check, since
//! the network cannot read it.

use pgl_env::EnvConfig;

use crate::error::LearnError;

/// `config` with the fields of `fragment` (TOML) replaced; an empty fragment changes nothing.
pub fn override_env(config: &EnvConfig, fragment: &str) -> Result<EnvConfig, LearnError> {
    let bad = |what: String| LearnError::Env(format!("--env {fragment:?}: {what}"));
    let patch: toml::Table = fragment.parse().map_err(|e: toml::de::Error| {
        bad(format!("not a TOML table of env fields: {}", e.message()))
    })?;
    let mut base = toml::Table::try_from(config).map_err(|e| {
        bad(format!(
            "the checkpoint's env config does not serialise: {e}"
        ))
    })?;
    merge(&mut base, patch);
    let cfg: EnvConfig = toml::Value::Table(base)
        .try_into()
        .map_err(|e: toml::de::Error| bad(e.message().to_string()))?;
    cfg.validate().map_err(|e| bad(e.to_string()))?;
    Ok(cfg)
}

/// Replaces `base`'s entries by `patch`'s, descending into tables present in both.
fn merge(base: &mut toml::Table, patch: toml::Table) {
    for (key, value) in patch {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(p)) => merge(b, p),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_are_replaced_and_the_rest_kept() {
        let base = EnvConfig {
            neighbours: Some(4),
            ..EnvConfig::default()
        };
        let c = override_env(&base, "parked_as_obstacles = true\n[prior]\nk = 4").unwrap();
        assert!(c.parked_as_obstacles);
        assert_eq!(c.prior.k, 4);
        assert_eq!(c.neighbours, Some(4));
        assert_eq!(c.prior.replan_off_path, base.prior.replan_off_path);
        assert_eq!(override_env(&base, "").unwrap(), base);
    }

    #[test]
    fn bad_fragments_name_what_is_wrong() {
        let base = EnvConfig::default();
        let e = override_env(&base, "parked_as_obstacle = true")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("parked_as_obstacle") && e.contains("unknown field"),
            "{e}"
        );
        let e = override_env(&base, "max_steps = \"long\"")
            .unwrap_err()
            .to_string();
        assert!(e.contains("max_steps") || e.contains("invalid type"), "{e}");
        let e = override_env(&base, "= 3").unwrap_err().to_string();
        assert!(e.contains("not a TOML table"), "{e}");
        let e = override_env(&base, "max_steps = 0")
            .unwrap_err()
            .to_string();
        assert!(e.contains("max_steps"), "{e}");
    }
}
