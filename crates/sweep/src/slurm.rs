//! Slurm job arrays for a prepared sweep: `sweep.sbatch` (or `sweep-0.sbatch`, `sweep-1.sbatch`,
//! … when the sweep has more runs than `MaxArraySize` allows in one array) whose task `i` runs
//! `pglqmix sweep run-one --manifest OUT/manifest.jsonl --index OFFSET+i`. Slurm signals the
//! batch shell `SIGNAL_LEAD_S` seconds before the time limit (`--signal=B:TERM@…`); the script
//! forwards it to `run-one`, which forwards it to `train` (checkpoint, exit 130), and then
//! requeues its own array task (`scontrol requeue`), whose next start resumes the run
//! (`#SBATCH --requeue` allows it). Options are checked here with messages that name the
//! option, the value and the allowed form.

use std::path::{Path, PathBuf};

use crate::error::{Result, SweepError};
use crate::manifest::{write_atomic, Layout};

/// Seconds before the time limit at which the batch shell gets SIGTERM.
pub const SIGNAL_LEAD_S: u64 = 120;

/// Slurm's default `MaxArraySize` (array indices go up to one less).
pub const DEFAULT_MAX_ARRAY_SIZE: usize = 1001;

/// The checked options of `pglqmix sweep --slurm`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SlurmOptions {
    /// `--partition`.
    pub partition: Option<String>,
    /// `--time`, normalised to `[D-]HH:MM:SS`.
    pub time: Option<String>,
    /// `--cpus-per-task`.
    pub cpus_per_task: Option<u32>,
    /// `--mem`, e.g. `4G`.
    pub mem: Option<String>,
    /// `--array-limit`: array tasks running at once (`%K`).
    pub array_limit: Option<u32>,
    /// The cluster's `MaxArraySize`: one array holds at most this many tasks.
    pub max_array_size: usize,
}

/// The raw option values, as typed.
#[derive(Clone, Debug, Default)]
pub struct RawSlurmOptions {
    /// `--partition`.
    pub partition: Option<String>,
    /// `--time`.
    pub time: Option<String>,
    /// `--cpus-per-task`.
    pub cpus_per_task: Option<String>,
    /// `--mem`.
    pub mem: Option<String>,
    /// `--array-limit`.
    pub array_limit: Option<String>,
    /// `--max-array-size`.
    pub max_array_size: Option<String>,
}

fn bad(option: &'static str, value: &str, allowed: &str) -> SweepError {
    SweepError::Slurm {
        option,
        value: value.to_string(),
        allowed: allowed.to_string(),
    }
}

fn positive(option: &'static str, v: &str) -> Result<u64> {
    v.trim()
        .parse::<u64>()
        .ok()
        .filter(|&n| n > 0 && n <= u64::from(u32::MAX))
        .ok_or_else(|| bad(option, v, "a positive whole number"))
}

/// Seconds of a `HH:MM:SS` or `D-HH:MM:SS` time limit.
pub fn parse_time(v: &str) -> Result<u64> {
    let allowed = "a time limit as HH:MM:SS or D-HH:MM:SS (minutes and seconds below 60)";
    let (days, rest) = match v.split_once('-') {
        Some((d, r)) => (d.parse::<u64>().map_err(|_| bad("time", v, allowed))?, r),
        None => (0, v),
    };
    let parts: Vec<&str> = rest.split(':').collect();
    if parts.len() != 3
        || parts
            .iter()
            .any(|p| p.is_empty() || !p.bytes().all(|b| b.is_ascii_digit()))
    {
        return Err(bad("time", v, allowed));
    }
    let n: Vec<u64> = parts
        .iter()
        .map(|p| p.parse().unwrap_or(u64::MAX))
        .collect();
    if n[1] >= 60 || n[2] >= 60 || n[0] >= 10_000 || days >= 10_000 {
        return Err(bad("time", v, allowed));
    }
    let secs = ((days * 24 + n[0]) * 60 + n[1]) * 60 + n[2];
    if secs <= SIGNAL_LEAD_S {
        return Err(bad(
            "time",
            v,
            &format!("more than {SIGNAL_LEAD_S} s: the runs are told to checkpoint {SIGNAL_LEAD_S} s before the limit"),
        ));
    }
    Ok(secs)
}

impl RawSlurmOptions {
    /// Checks every option.
    pub fn check(&self) -> Result<SlurmOptions> {
        let partition = match &self.partition {
            Some(p) if p.is_empty() || p.chars().any(|c| c.is_whitespace() || c == '\'') => {
                return Err(bad(
                    "partition",
                    p,
                    "a partition name without spaces or quotes",
                ))
            }
            p => p.clone(),
        };
        let time = match &self.time {
            Some(t) => {
                parse_time(t)?;
                Some(t.clone())
            }
            None => None,
        };
        let mem = match &self.mem {
            Some(m) => {
                let digits = m.trim_end_matches(['K', 'M', 'G', 'T']);
                let ok = !digits.is_empty()
                    && m.len() - digits.len() <= 1
                    && digits.bytes().all(|b| b.is_ascii_digit())
                    && digits.parse::<u64>().is_ok_and(|n| n > 0);
                if !ok {
                    return Err(bad(
                        "mem",
                        m,
                        "a positive amount with an optional unit K, M, G or T (e.g. 4G)",
                    ));
                }
                Some(m.clone())
            }
            None => None,
        };
        let cpus_per_task = self
            .cpus_per_task
            .as_deref()
            .map(|v| positive("cpus-per-task", v))
            .transpose()?;
        let array_limit = self
            .array_limit
            .as_deref()
            .map(|v| positive("array-limit", v))
            .transpose()?;
        let max_array_size = match self.max_array_size.as_deref() {
            Some(v) => {
                let n = positive("max-array-size", v)?;
                if n < 2 {
                    return Err(bad(
                        "max-array-size",
                        v,
                        "at least 2 (Slurm's MaxArraySize; its default is 1001)",
                    ));
                }
                n as usize
            }
            None => DEFAULT_MAX_ARRAY_SIZE,
        };
        Ok(SlurmOptions {
            partition,
            time,
            cpus_per_task: cpus_per_task.map(|c| c as u32),
            mem,
            array_limit: array_limit.map(|c| c as u32),
            max_array_size,
        })
    }
}

fn quote(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', "'\\''"))
}

/// The text of one array script covering runs `offset .. offset + count`.
fn script(
    opts: &SlurmOptions,
    exe: &Path,
    layout: &Layout,
    name: &str,
    offset: usize,
    count: usize,
    retry_failed: bool,
) -> String {
    let root = &layout.root;
    let mut s = String::from("#!/bin/bash\n");
    s.push_str(&format!(
        "# Made by `pglqmix sweep --slurm`: runs {offset} to {} of {}, one array task\n\
         # each. Submit with `sbatch {}`; watch with `squeue --me` and `tail {}/logs/*.log`.\n",
        offset + count - 1,
        quote(&layout.manifest()),
        quote(&root.join(format!("{name}.sbatch"))),
        root.display()
    ));
    let limit = opts.array_limit.map_or(String::new(), |k| format!("%{k}"));
    let sweep_name = root
        .file_name()
        .map_or_else(|| "sweep".into(), |n| n.to_string_lossy().into_owned());
    let part = name.strip_prefix("sweep").unwrap_or_default();
    s.push_str(&format!("#SBATCH --job-name=pglqmix-{sweep_name}{part}\n"));
    s.push_str(&format!("#SBATCH --array=0-{}{limit}\n", count - 1));
    s.push_str(&format!(
        "#SBATCH --output={}/logs/slurm-%A_%a.out\n",
        root.display()
    ));
    s.push_str("#SBATCH --open-mode=append\n#SBATCH --requeue\n");
    s.push_str(&format!("#SBATCH --signal=B:TERM@{SIGNAL_LEAD_S}\n"));
    if let Some(p) = &opts.partition {
        s.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    if let Some(t) = &opts.time {
        s.push_str(&format!("#SBATCH --time={t}\n"));
    }
    if let Some(c) = opts.cpus_per_task {
        s.push_str(&format!("#SBATCH --cpus-per-task={c}\n"));
    }
    if let Some(m) = &opts.mem {
        s.push_str(&format!("#SBATCH --mem={m}\n"));
    }
    let retry = if retry_failed { " --retry-failed" } else { "" };
    s.push_str(&format!(
        r#"set -u
# Training threads: the task's CPUs.
export PGL_NN_THREADS="${{SLURM_CPUS_PER_TASK:-1}}"
index=$(( {offset} + SLURM_ARRAY_TASK_ID ))
{exe} sweep run-one --manifest {manifest} --index "$index"{retry} &
child=$!
# Slurm's warning before the time limit (and scancel --signal=TERM --batch): pass it on, so
# that train saves its checkpoint and run-one exits 130.
trap 'kill -TERM "$child" 2>/dev/null' TERM
while :; do
  wait "$child"; status=$?
  # wait returns early when the trap runs; wait again while the run is saving.
  if [ "$status" -gt 128 ] && kill -0 "$child" 2>/dev/null; then continue; fi
  break
done
if [ "$status" -eq 130 ]; then
  echo "run $index interrupted with its checkpoint saved: requeueing the task to resume it"
  scontrol requeue "${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}"
fi
exit "$status"
"#,
        exe = quote(exe),
        manifest = quote(&layout.manifest()),
    ));
    s
}

/// Writes the array scripts for `n_runs` runs; returns their paths (one `sweep.sbatch`, or
/// `sweep-0.sbatch`, `sweep-1.sbatch`, … of at most `max_array_size` tasks each).
pub fn write_scripts(
    layout: &Layout,
    n_runs: usize,
    exe: &Path,
    opts: &SlurmOptions,
    retry_failed: bool,
) -> Result<Vec<PathBuf>> {
    // Slurm opens each task's output file before the task starts: its folder must exist.
    let logs = layout.root.join("logs");
    std::fs::create_dir_all(&logs).map_err(|e| SweepError::io(&logs, e))?;
    let per = opts.max_array_size.max(1);
    let chunks = n_runs.div_ceil(per).max(1);
    let mut out = Vec::new();
    for c in 0..chunks {
        let offset = c * per;
        let count = per.min(n_runs - offset);
        let name = if chunks == 1 {
            "sweep".to_string()
        } else {
            format!("sweep-{c}")
        };
        let path = layout.root.join(format!("{name}.sbatch"));
        write_atomic(
            &path,
            script(opts, exe, layout, &name, offset, count, retry_failed).as_bytes(),
        )?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755))
                .map_err(|e| SweepError::io(&path, e))?;
        }
        out.push(path);
    }
    // Scripts of an earlier, larger split would submit runs twice: remove them.
    let first_stale = if chunks == 1 { 0 } else { chunks };
    for c in first_stale.. {
        let stale = layout.root.join(format!("sweep-{c}.sbatch"));
        if !stale.exists() {
            break;
        }
        std::fs::remove_file(&stale).map_err(|e| SweepError::io(&stale, e))?;
    }
    if chunks > 1 {
        let single = layout.root.join("sweep.sbatch");
        if single.exists() {
            std::fs::remove_file(&single).map_err(|e| SweepError::io(&single, e))?;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw() -> RawSlurmOptions {
        RawSlurmOptions::default()
    }

    #[test]
    fn times_are_checked_and_converted() {
        assert_eq!(parse_time("01:30:00").unwrap(), 5400);
        assert_eq!(parse_time("2-00:00:10").unwrap(), 2 * 86400 + 10);
        for bad in [
            "90",
            "1:60:00",
            "00:01:00",
            "a-01:00:00",
            "01:00",
            "1::0",
            "-1:00:00",
        ] {
            let e = parse_time(bad).unwrap_err().to_string();
            assert!(e.starts_with(&format!("--time {bad}:")), "{e}");
        }
    }

    #[test]
    fn options_name_the_flag_and_what_is_allowed() {
        let e = RawSlurmOptions {
            cpus_per_task: Some("0".into()),
            ..raw()
        }
        .check()
        .unwrap_err();
        assert_eq!(e.to_string(), "--cpus-per-task 0: a positive whole number");
        let e = RawSlurmOptions {
            mem: Some("4GB".into()),
            ..raw()
        }
        .check()
        .unwrap_err();
        assert!(
            e.to_string().starts_with("--mem 4GB: a positive amount"),
            "{e}"
        );
        let e = RawSlurmOptions {
            array_limit: Some("x".into()),
            ..raw()
        }
        .check()
        .unwrap_err();
        assert!(e.to_string().starts_with("--array-limit x:"), "{e}");
        let e = RawSlurmOptions {
            partition: Some("a b".into()),
            ..raw()
        }
        .check()
        .unwrap_err();
        assert!(e.to_string().starts_with("--partition a b:"), "{e}");
        let ok = RawSlurmOptions {
            mem: Some("512M".into()),
            cpus_per_task: Some("2".into()),
            max_array_size: Some("4".into()),
            ..raw()
        }
        .check()
        .unwrap();
        assert_eq!((ok.cpus_per_task, ok.max_array_size), (Some(2), 4));
        assert_eq!(
            raw().check().unwrap().max_array_size,
            DEFAULT_MAX_ARRAY_SIZE
        );
    }

    #[test]
    fn arrays_are_split_at_the_max_array_size() {
        let dir = tempfile::tempdir().unwrap();
        let layout = Layout::new(dir.path());
        let opts = SlurmOptions {
            array_limit: Some(2),
            time: Some("00:10:00".into()),
            max_array_size: 4,
            ..Default::default()
        };
        let paths = write_scripts(&layout, 10, Path::new("/bin/pglqmix"), &opts, false).unwrap();
        assert_eq!(paths.len(), 3);
        assert!(
            dir.path().join("logs").is_dir(),
            "Slurm's output folder exists"
        );
        let last = std::fs::read_to_string(&paths[2]).unwrap();
        assert!(last.contains("#SBATCH --array=0-1%2\n"), "{last}");
        assert!(
            last.contains("index=$(( 8 + SLURM_ARRAY_TASK_ID ))"),
            "{last}"
        );
        assert!(last.contains("#SBATCH --time=00:10:00\n"), "{last}");
        assert!(last.contains("#SBATCH --requeue\n") && last.contains("--signal=B:TERM@120"));
        assert!(
            last.contains("'/bin/pglqmix' sweep run-one --manifest"),
            "{last}"
        );
        let first = std::fs::read_to_string(&paths[0]).unwrap();
        assert!(first.contains("#SBATCH --array=0-3%2\n"), "{first}");
        // A smaller sweep afterwards: one script, the split ones removed.
        let paths = write_scripts(&layout, 3, Path::new("/bin/pglqmix"), &opts, true).unwrap();
        assert_eq!(paths, [dir.path().join("sweep.sbatch")]);
        assert!(!dir.path().join("sweep-0.sbatch").exists());
        let one = std::fs::read_to_string(&paths[0]).unwrap();
        assert!(one.contains("--index \"$index\" --retry-failed &"), "{one}");
        assert!(one.contains("#SBATCH --array=0-2%2\n"), "{one}");
        let unlimited = SlurmOptions {
            max_array_size: 4,
            ..Default::default()
        };
        let paths =
            write_scripts(&layout, 3, Path::new("/bin/pglqmix"), &unlimited, false).unwrap();
        let one = std::fs::read_to_string(&paths[0]).unwrap();
        assert!(
            one.contains("#SBATCH --array=0-2\n") && !one.contains("--time"),
            "{one}"
        );
    }
}
