//! Sharded builds: `--shard I/N` of `build-db` and `shapecomplete-train dataset`.
//!
//! A build's work list (its planned shapes, in plan order) is cut into `N` slices, and
//! shard `I` makes job `j` exactly when `j mod N = I`. Shards are **0-based**
//! (`0/3`, `1/3`, `2/3`), like a Kubernetes Indexed Job's `JOB_COMPLETION_INDEX`. The
//! interleaving spreads every class (and the costly and cheap shapes) evenly over the
//! shards. A shard's output records which shard of how many it is and the fingerprint
//! of the whole plan ([`plan_fingerprint`]: every build parameter, the classifier, the
//! job list), and the merge (`shapecomplete merge-db`, `shapecomplete-train
//! merge-datasets --shards`) takes the jobs back in plan order: its result has the
//! same bytes as a single build with the same arguments. [`check_complete`] is the
//! merge's common check: all `N` shards, of one plan, each exactly once.
//!
//! Imports: nothing of the crate.

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// Shard `index` of `count` (0-based: `index < count`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Shard {
    /// This shard's number, `0..count`.
    pub index: usize,
    /// How many shards the build is cut into (at least 1).
    pub count: usize,
}

impl Shard {
    /// The whole build as one shard (`0/1`).
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Shard `index` of `count`; an error unless `count ≥ 1` and `index < count`.
    pub fn new(index: usize, count: usize) -> Result<Self, String> {
        if count == 0 {
            return Err("the shard count N of --shard I/N must be at least 1".into());
        }
        if index >= count {
            return Err(format!(
                "shard {index}/{count}: shards are numbered from 0, so I must be 0..={} \
                 (JOB_COMPLETION_INDEX of an Indexed Job)",
                count - 1
            ));
        }
        Ok(Shard { index, count })
    }

    /// Whether this shard makes job `j` of the plan.
    pub fn owns(&self, job: usize) -> bool {
        job % self.count == self.index
    }

    /// How many of `total` planned jobs this shard makes.
    pub fn share(&self, total: usize) -> usize {
        (total + self.count - 1 - self.index) / self.count
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = String;

    /// Parses `I/N` (0-based `I`), e.g. `0/3`.
    fn from_str(s: &str) -> Result<Self, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("--shard {s:?}: expected I/N, e.g. 0/3 (0-based I)"))?;
        let num = |t: &str, what: &str| {
            t.trim()
                .parse::<usize>()
                .map_err(|_| format!("--shard {s:?}: {what} {t:?} is not a whole number"))
        };
        Shard::new(num(i, "I")?, num(n, "N")?)
    }
}

/// FNV-1a 64 over `parts`, each followed by a zero byte (so `["ab", "c"]` and
/// `["a", "bc"]` differ): the plan fingerprint of a sharded build.
pub fn plan_fingerprint<S: AsRef<str>>(parts: impl IntoIterator<Item = S>) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for p in parts {
        for b in p.as_ref().bytes().chain([0]) {
            h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

/// What a merge knows of one shard before it reads its contents.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShardId {
    /// Where the shard was read from.
    pub dir: PathBuf,
    /// Which shard it is.
    pub shard: Shard,
    /// Its plan fingerprint (16 hex digits).
    pub plan: String,
    /// Its build parameters (`name=value` lines), to name what differs.
    pub parameters: Vec<String>,
}

/// Checks that `shards` are one complete build: every one of the same parameters, the
/// same plan and the same count `N`, each index `0..N` exactly once. On success returns the permutation
/// that orders them by index (`order[i]` = the position in `shards` of shard `i`).
/// The error names the folders and says what is missing, duplicated or different.
pub fn check_complete(shards: &[ShardId]) -> Result<Vec<usize>, String> {
    let Some(first) = shards.first() else {
        return Err("no shard folders given".into());
    };
    for s in &shards[1..] {
        if s.shard.count != first.shard.count {
            return Err(format!(
                "{} is shard {} but {} is shard {}: the shards come from builds cut into \
                 different counts",
                s.dir.display(),
                s.shard,
                first.dir.display(),
                first.shard
            ));
        }
        if let Some((a, b)) = s
            .parameters
            .iter()
            .zip(&first.parameters)
            .find(|(a, b)| a != b)
        {
            return Err(format!(
                "{} (shard {}) was built with {a}, {} (shard {}) with {b}: every shard must \
                 be built with the same arguments and models",
                s.dir.display(),
                s.shard,
                first.dir.display(),
                first.shard
            ));
        }
        if s.plan != first.plan {
            return Err(format!(
                "{} (shard {}) and {} (shard {}) are of different builds (plan fingerprints \
                 {} and {}): every shard must be built with the same arguments, models and \
                 inputs",
                s.dir.display(),
                s.shard,
                first.dir.display(),
                first.shard,
                s.plan,
                first.plan
            ));
        }
    }
    let n = first.shard.count;
    let mut order: Vec<Option<usize>> = vec![None; n];
    for (k, s) in shards.iter().enumerate() {
        if let Some(prev) = order[s.shard.index] {
            return Err(format!(
                "shard {} is given twice: {} and {}",
                s.shard,
                shards[prev].dir.display(),
                s.dir.display()
            ));
        }
        order[s.shard.index] = Some(k);
    }
    let missing: Vec<String> = (0..n)
        .filter(|&i| order[i].is_none())
        .map(|i| format!("{i}/{n}"))
        .collect();
    if !missing.is_empty() {
        return Err(format!(
            "incomplete build: shard{} {} {} missing ({} of {n} given)",
            if missing.len() == 1 { "" } else { "s" },
            missing.join(", "),
            if missing.len() == 1 { "is" } else { "are" },
            shards.len()
        ));
    }
    Ok(order.into_iter().map(|k| k.expect("all present")).collect())
}

/// [`check_complete`] over shard folders and what each one's record says (its shard,
/// plan fingerprint and parameters), in the same order: what `merge-db` and
/// `merge-datasets --shards` run before they read any contents.
pub fn check_folders<'a>(
    dirs: &[PathBuf],
    records: impl IntoIterator<Item = (Shard, &'a str, &'a [String])>,
) -> Result<Vec<usize>, String> {
    let ids: Vec<ShardId> = dirs
        .iter()
        .zip(records)
        .map(|(dir, (shard, plan, parameters))| ShardId {
            dir: dir.clone(),
            shard,
            plan: plan.to_string(),
            parameters: parameters.to_vec(),
        })
        .collect();
    check_complete(&ids)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn id(dir: &str, i: usize, n: usize, plan: &str) -> ShardId {
        ShardId {
            dir: dir.into(),
            shard: Shard::new(i, n).unwrap(),
            plan: plan.into(),
            parameters: vec!["seed=1".into(), "per_class=2".into()],
        }
    }

    #[test]
    fn parses_and_validates_i_of_n() {
        assert_eq!("0/3".parse::<Shard>().unwrap(), Shard::new(0, 3).unwrap());
        assert_eq!("2/3".parse::<Shard>().unwrap().to_string(), "2/3");
        assert_eq!("0/1".parse::<Shard>().unwrap(), Shard::WHOLE);
        for (bad, why) in [
            ("3/3", "numbered from 0"),
            ("1/0", "at least 1"),
            ("3", "expected I/N"),
            ("a/3", "not a whole number"),
            ("-1/3", "not a whole number"),
            ("1/x", "not a whole number"),
        ] {
            let e = bad.parse::<Shard>().unwrap_err();
            assert!(e.contains(why), "{bad}: {e}");
        }
    }

    #[test]
    fn shards_partition_the_work_list() {
        for total in [0, 1, 5, 16, 17] {
            for n in 1..=5 {
                let shards: Vec<Shard> = (0..n).map(|i| Shard::new(i, n).unwrap()).collect();
                for j in 0..total {
                    assert_eq!(shards.iter().filter(|s| s.owns(j)).count(), 1);
                }
                for s in &shards {
                    assert_eq!(s.share(total), (0..total).filter(|&j| s.owns(j)).count());
                }
            }
        }
    }

    #[test]
    fn fingerprints_separate_their_parts() {
        assert_ne!(plan_fingerprint(["ab", "c"]), plan_fingerprint(["a", "bc"]));
        assert_eq!(
            plan_fingerprint(["x"]),
            plan_fingerprint(vec!["x".to_string()])
        );
    }

    #[test]
    fn completeness_is_checked() {
        let ok = [id("c", 2, 3, "p"), id("a", 0, 3, "p"), id("b", 1, 3, "p")];
        assert_eq!(check_complete(&ok).unwrap(), [1, 2, 0]);
        let e = check_complete(&ok[..2]).unwrap_err();
        assert!(e.contains("shard 1/3 is missing"), "{e}");
        assert!(e.contains("incomplete"), "{e}");
        let e = check_complete(&[ok[0].clone(), ok[1].clone(), id("d", 2, 3, "p")]).unwrap_err();
        assert!(
            e.contains("given twice") && e.contains('c') && e.contains('d'),
            "{e}"
        );
        let e = check_complete(&[ok[0].clone(), ok[1].clone(), id("b", 1, 3, "q")]).unwrap_err();
        assert!(e.contains("different builds"), "{e}");
        let mut seed2 = id("b", 1, 3, "q");
        seed2.parameters[0] = "seed=2".into();
        let e = check_complete(&[ok[0].clone(), ok[1].clone(), seed2]).unwrap_err();
        assert!(
            e.contains("built with seed=2") && e.contains("with seed=1"),
            "{e}"
        );
        let e = check_complete(&[ok[0].clone(), id("b", 1, 2, "p")]).unwrap_err();
        assert!(e.contains("different counts"), "{e}");
        assert!(check_complete(&[]).unwrap_err().contains("no shard"));
        assert_eq!(check_complete(&[id("w", 0, 1, "p")]).unwrap(), [0]);
    }
}
