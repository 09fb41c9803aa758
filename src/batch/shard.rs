//! Splitting one job over many processes (a Slurm array, a Kubernetes Indexed Job):
//! shard `i` of `n` takes the views `i, i + n, i + 2n, …` of the whole list, so the
//! shards together render every view exactly once, and each shard's share is spread
//! over the list (neighbouring views, often alike in cost, go to different shards).
use anyhow::{bail, Context, Result};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N` (0 ≤ I < N).
    pub fn parse(s: &str) -> Result<Shard> {
        let (i, n) = s
            .split_once('/')
            .with_context(|| format!("--shard {s}: write it as I/N, e.g. 0/4"))?;
        let index: usize = i
            .trim()
            .parse()
            .with_context(|| format!("--shard {s}: {i} is not a shard index"))?;
        let count: usize = n
            .trim()
            .parse()
            .with_context(|| format!("--shard {s}: {n} is not a shard count"))?;
        Shard::new(index, count).with_context(|| format!("--shard {s}"))
    }

    pub fn new(index: usize, count: usize) -> Result<Shard> {
        if count == 0 {
            bail!("the shard count must be at least 1");
        }
        if index >= count {
            bail!("shard index {index} is not below the count {count} (indices start at 0)");
        }
        Ok(Shard { index, count })
    }

    /// The shard a cluster scheduler assigned through the environment, if any, with a
    /// line saying where it came from: Slurm's job arrays (`SLURM_ARRAY_TASK_ID`, made
    /// 0-based with `SLURM_ARRAY_TASK_MIN`, and `SLURM_ARRAY_TASK_COUNT`), or a
    /// Kubernetes Indexed Job (`JOB_COMPLETION_INDEX`, with the count from
    /// `ASHRAY_SHARD_COUNT`, since Kubernetes does not export `completions`).
    pub fn from_env(var: impl Fn(&str) -> Option<String>) -> Result<Option<(Shard, String)>> {
        let num = |name: &str| -> Result<Option<usize>> {
            match var(name) {
                None => Ok(None),
                Some(v) => v
                    .trim()
                    .parse()
                    .map(Some)
                    .with_context(|| format!("{name}={v} is not a number")),
            }
        };
        if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let count = num("SLURM_ARRAY_TASK_COUNT")?
                .context("SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not")?;
            let index = id
                .checked_sub(min)
                .context("SLURM_ARRAY_TASK_ID is below SLURM_ARRAY_TASK_MIN")?;
            // Arrays with a step (--array=0-30:10) number tasks sparsely: the count of
            // tasks is then not the span of ids, and every view would not be covered.
            if let Some(step) = num("SLURM_ARRAY_TASK_STEP")? {
                if step != 1 {
                    bail!("SLURM_ARRAY_TASK_STEP={step}: use an array without a step (e.g. --array=0-{})", count - 1);
                }
            }
            let s = Shard::new(index, count).context("from SLURM_ARRAY_TASK_*")?;
            return Ok(Some((
                s,
                format!("shard {index}/{count} from SLURM_ARRAY_TASK_ID"),
            )));
        }
        if let Some(index) = num("JOB_COMPLETION_INDEX")? {
            let count = num("ASHRAY_SHARD_COUNT")?.context(
                "JOB_COMPLETION_INDEX is set (a Kubernetes Indexed Job) but ASHRAY_SHARD_COUNT \
                 is not: set it to the job's completions, or pass --shard I/N",
            )?;
            let s = Shard::new(index, count).context("from JOB_COMPLETION_INDEX")?;
            return Ok(Some((
                s,
                format!("shard {index}/{count} from JOB_COMPLETION_INDEX"),
            )));
        }
        Ok(None)
    }

    /// Whether the view at `index` of the whole list is this shard's.
    pub fn takes(&self, index: usize) -> bool {
        index % self.count == self.index
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_views() {
        let n = 5;
        let mut hits = vec![0; 23];
        for i in 0..n {
            let s = Shard::parse(&format!("{i}/{n}")).unwrap();
            for (v, h) in hits.iter_mut().enumerate() {
                if s.takes(v) {
                    *h += 1;
                }
            }
        }
        assert!(hits.iter().all(|&h| h == 1), "{hits:?}");
        for bad in ["3", "4/4", "1/0", "a/2", "-1/2"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn slurm_and_kubernetes_variables() {
        let env = |pairs: &'static [(&'static str, &'static str)]| {
            move |k: &str| pairs.iter().find(|p| p.0 == k).map(|p| p.1.to_string())
        };
        let s = Shard::from_env(env(&[
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]))
        .unwrap()
        .unwrap();
        assert_eq!(s.0, Shard { index: 2, count: 4 });
        let s = Shard::from_env(env(&[
            ("JOB_COMPLETION_INDEX", "0"),
            ("ASHRAY_SHARD_COUNT", "8"),
        ]))
        .unwrap()
        .unwrap();
        assert_eq!(s.0, Shard { index: 0, count: 8 });
        assert!(Shard::from_env(env(&[("JOB_COMPLETION_INDEX", "0")])).is_err());
        assert!(Shard::from_env(env(&[])).unwrap().is_none());
    }
}
