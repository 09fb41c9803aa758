//! `ashray batch JOB.json`: many scenes, each with its views, settings and outputs, in
//! one process on one device. A task is written with the options of `ashray render`
//! (docs/batch.md, "Job files"); a task that fails is reported and the others go on.
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser};
use serde_json::{json, Map, Value};

use crate::views_cmd::{self, CameraPick, Shared};
use crate::{DeviceArgs, RenderArgs};

#[derive(Args)]
pub struct BatchArgs {
    /// The job file, JSON (`{"defaults": {...}, "tasks": [{"scene": ..., ...}, ...]}`)
    /// or TOML (`.toml`: a `[defaults]` table and `[[tasks]]`), each task's keys the
    /// long options of `ashray render` (docs/batch.md).
    #[arg(value_name = "JOB")]
    job: PathBuf,
    /// Stop at the first task that fails (by default the rest still run, and the exit
    /// status says that some failed).
    #[arg(long)]
    fail_fast: bool,
    /// Print one JSON object (every task's summary) instead of a line per task.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    dev: DeviceArgs,
    /// Do not read or write the on-disk pipeline cache.
    #[arg(long)]
    no_cache: bool,
}

/// One task's options parsed as `ashray render` parses its command line.
#[derive(Parser)]
#[command(name = "task", no_binary_name = true)]
struct TaskCli {
    #[command(flatten)]
    render: RenderArgs,
}

/// Options of `ashray render` whose values are paths: relative ones are taken from the
/// job file's folder, not from wherever ashray happens to be started.
const PATH_KEYS: &[&str] = &[
    "scene",
    "output",
    "views",
    "transforms",
    "log",
    "asset_root",
];

/// Options that belong to the whole batch (one device for every task).
const BATCH_KEYS: &[&str] = &["device", "validate", "no_cache"];

/// The most tasks a job file may hold (each is at least one scene load).
const MAX_TASKS: usize = 1 << 20;

/// A task's command line: `key: value` → `--key value` (underscores become hyphens),
/// `true` → `--key`, `false`/`null` → nothing, a list → the option once per element.
fn task_args(task: &Map<String, Value>, base: &Path) -> Result<Vec<String>> {
    let mut args = Vec::new();
    let mut scene = None;
    for (key, value) in task {
        let key = key.replace('-', "_");
        if BATCH_KEYS.contains(&key.as_str()) {
            bail!(
                "`{key}` applies to the whole batch: give it to `ashray batch` (--{})",
                key.replace('_', "-")
            );
        }
        let values: Vec<&Value> = match value {
            Value::Array(list) => list.iter().collect(),
            v => vec![v],
        };
        for v in values {
            let text = match v {
                Value::Null | Value::Bool(false) => continue,
                Value::Bool(true) => None,
                Value::Number(n) => Some(n.to_string()),
                Value::String(s) => Some(s.clone()),
                other => {
                    bail!("`{key}`: {other} is not a number, string, boolean or list of those")
                }
            };
            let text = match text {
                Some(t) if PATH_KEYS.contains(&key.as_str()) && !t.starts_with("builtin:") => {
                    Some(base.join(&t).to_string_lossy().into_owned())
                }
                t => t,
            };
            if key == "scene" {
                scene = Some(text.with_context(|| "`scene` needs a value")?);
                continue;
            }
            args.push(format!("--{}", key.replace('_', "-")));
            args.extend(text);
        }
    }
    // The scene last, after `--`, so that a name starting with '-' stays a name.
    if let Some(s) = scene {
        args.push("--".into());
        args.push(s);
    }
    Ok(args)
}

/// The tasks of a job file, each the merged defaults and task, as `ashray render`
/// options.
fn read_job(path: &Path) -> Result<Vec<(String, RenderArgs)>> {
    let name = path.display();
    let meta =
        std::fs::metadata(path).with_context(|| format!("{name}: cannot read the job file"))?;
    if !meta.is_file() || meta.len() > 256 << 20 {
        bail!("{name}: the job file must be a regular file of at most 256 MiB");
    }
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{name}: cannot read the job file"))?;
    let toml = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    let job: Value = if toml {
        toml::from_str(&text).with_context(|| format!("{name}: not a TOML job file"))?
    } else {
        serde_json::from_str(&text).with_context(|| format!("{name}: not JSON"))?
    };
    let Value::Object(job) = job else {
        bail!("{name}: a job file is an object {{\"defaults\": {{...}}, \"tasks\": [...]}}");
    };
    for key in job.keys() {
        if key != "defaults" && key != "tasks" {
            bail!("{name}: unknown key `{key}` (a job file has `defaults` and `tasks`)");
        }
    }
    let defaults = match job.get("defaults") {
        None => Map::new(),
        Some(Value::Object(d)) => d.clone(),
        Some(_) => bail!("{name}: `defaults` must be an object of render options"),
    };
    let Some(Value::Array(tasks)) = job.get("tasks") else {
        bail!("{name}: `tasks` must be a list of tasks");
    };
    if tasks.is_empty() {
        bail!("{name}: the job has no tasks");
    }
    if tasks.len() > MAX_TASKS {
        bail!(
            "{name}: {} tasks are more than the {MAX_TASKS} a job may hold",
            tasks.len()
        );
    }
    let base = path.parent().unwrap_or(Path::new(""));
    let mut out = Vec::with_capacity(tasks.len());
    for (i, t) in tasks.iter().enumerate() {
        let Value::Object(t) = t else {
            bail!("{name}: task {i} is not an object of render options");
        };
        let mut merged = defaults.clone();
        for (k, v) in t {
            merged.insert(k.replace('-', "_"), v.clone());
        }
        let label = match merged.get("scene") {
            Some(Value::String(s)) => format!("task {i} ({s})"),
            _ => format!("task {i}"),
        };
        let args = task_args(&merged, base).with_context(|| format!("{name}: {label}"))?;
        let cli = TaskCli::try_parse_from(&args)
            .map_err(|e| anyhow::anyhow!("{name}: {label}: {}", e.render().to_string().trim()))?;
        out.push((label, cli.render));
    }
    Ok(out)
}

pub fn batch_cmd(b: &BatchArgs) -> Result<()> {
    // Every task is parsed before the first renders: a typo in task 900 is found now.
    let tasks = read_job(&b.job)?;
    let devices = batch_devices(&b.dev)?;
    let cancel = crate::interrupt_handler();
    let tasks: Vec<(String, RenderArgs)> = tasks
        .into_iter()
        .map(|(label, mut a)| {
            a.dev = b.dev.clone();
            a.no_cache = b.no_cache;
            (label, a)
        })
        .collect();
    // One worker per device, each with its own Vulkan device and pipelines, taking the
    // next task from one shared counter: a fast device simply takes more tasks.
    let queue = TaskQueue {
        tasks: &tasks,
        next: AtomicUsize::new(0),
        stop: AtomicBool::new(false),
        results: Mutex::new(vec![None; tasks.len()]),
        fail_fast: b.fail_fast,
        json: b.json,
        workers: devices.len(),
    };
    let torn_down: Vec<Result<()>> = std::thread::scope(|scope| {
        let handles: Vec<_> = devices
            .iter()
            .enumerate()
            .map(|(w, device)| {
                let (queue, cancel) = (&queue, &cancel);
                scope.spawn(move || queue.work(scope, w, device.clone(), b.dev.validate, cancel))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join().unwrap_or_else(|_| {
                    Err(anyhow::anyhow!("internal error: a batch worker panicked"))
                })
            })
            .collect()
    });
    let results = queue
        .results
        .into_inner()
        .expect("no worker holds the lock now");
    let interrupted = results.iter().flatten().any(|r| r.1);
    // Tasks no worker reached (after --fail-fast, Ctrl-C, or with no device left).
    let not_run = results.iter().filter(|r| r.is_none()).count();
    let results: Vec<Value> = results.into_iter().flatten().map(|r| r.0).collect();
    let failed = results.iter().filter(|r| r["ok"] == false).count();
    if b.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&json!({
                "job": b.job,
                "devices": devices,
                "tasks": results,
                "failed": failed,
                "not_run": not_run,
                "interrupted": interrupted,
            }))?
        );
    } else {
        println!(
            "{}: {} tasks, {failed} failed{}",
            b.job.display(),
            results.len(),
            if not_run > 0 {
                format!(", {not_run} not run")
            } else {
                String::new()
            }
        );
    }
    torn_down.into_iter().collect::<Result<Vec<()>>>()?;
    if interrupted {
        return Err(ashray::render::control::Interrupted).context("the batch was stopped");
    }
    if failed > 0 {
        bail!("{failed} of {} tasks failed", results.len());
    }
    if not_run > 0 {
        bail!("{not_run} of {} tasks were not run", tasks.len());
    }
    Ok(())
}

/// The devices of `--device` for a batch: one worker each. `all` is every usable
/// Vulkan device; `0,1` (indices or name substrings, as `ashray devices` lists them) a
/// list, where a device may be named twice to run two workers on it (one loads and
/// uploads while the other renders); anything else, or nothing, one device.
fn batch_devices(dev: &DeviceArgs) -> Result<Vec<Option<String>>> {
    let Some(sel) = dev.device.as_deref().map(str::trim) else {
        return Ok(vec![None]);
    };
    if sel.eq_ignore_ascii_case("all") {
        let usable: Vec<Option<String>> = ashray::vk::VulkanContext::list_devices()?
            .iter()
            .filter(|d| ashray::vk::devices::usable(d).is_ok())
            .map(|d| Some(d.index.to_string()))
            .collect();
        if usable.is_empty() {
            bail!(
                "--device all: no usable Vulkan device. {}",
                ashray::vk::devices::INSTALL_HINT
            );
        }
        return Ok(usable);
    }
    let list: Vec<Option<String>> = sel.split(',').map(|d| Some(d.trim().to_string())).collect();
    if list.iter().any(|d| d.as_deref() == Some("")) {
        bail!("--device {sel}: an empty name in the list (write e.g. 0,1)");
    }
    Ok(list)
}

/// The job's tasks and what the workers share: the next task to take, whether to stop
/// taking, and each task's result (its JSON record; `true` when it was interrupted).
struct TaskQueue<'a> {
    tasks: &'a [(String, RenderArgs)],
    next: AtomicUsize,
    stop: AtomicBool,
    results: Mutex<Vec<Option<(Value, bool)>>>,
    fail_fast: bool,
    json: bool,
    workers: usize,
}

impl<'a> TaskQueue<'a> {
    /// The next task no worker has taken, or `None` when all are taken or the batch
    /// stops.
    fn take(&self) -> Option<usize> {
        if self.stop.load(Ordering::SeqCst) {
            return None;
        }
        let k = self.next.fetch_add(1, Ordering::SeqCst);
        (k < self.tasks.len()).then_some(k)
    }

    /// Worker `w`: renders tasks on `device` until none is left, then tears its device
    /// down (failing if the validation layer spoke). While task k renders, a thread
    /// loads the worker's next task's scene (parsing, decoding buffers and textures,
    /// building the BVH): on a GPU the two overlap, and the device waits less between
    /// scenes. A worker holds at most two scenes at once.
    fn work<'s>(
        &'s self,
        scope: &'s std::thread::Scope<'s, '_>,
        w: usize,
        device: Option<String>,
        validate: bool,
        cancel: &ashray::render::control::Cancel,
    ) -> Result<()>
    where
        'a: 's,
    {
        let mut shared = Shared::default();
        shared.summaries = self.json.then(Vec::new);
        // Several workers on one terminal: their progress bars would overwrite each
        // other, so they print a line per view instead.
        shared.no_bar = self.workers > 1;
        let args = |k: usize| {
            let mut a = self.tasks[k].1.clone();
            a.dev.device.clone_from(&device);
            a
        };
        let load = |k: usize| {
            let a = args(k);
            scope.spawn(move || load_task(&a))
        };
        let mut next = self.take().map(|k| (k, load(k)));
        while let Some((k, handle)) = next.take() {
            if self.stop.load(Ordering::SeqCst) {
                // Taken before the batch stopped: its load is waited for and dropped.
                let _ = handle.join();
                break;
            }
            let loaded = handle.join().unwrap_or_else(|_| {
                Err(anyhow::anyhow!("internal error: the scene loader panicked"))
            });
            next = self.take().map(|k| (k, load(k)));
            let label = &self.tasks[k].0;
            let a = args(k);
            let result = loaded.and_then(|(input, pick)| {
                views_cmd::render_views_with(&a, input, &pick, &mut shared, cancel)
            });
            // The summary the task's render left (with --json), whether or not it failed.
            let summary = shared.summaries.as_mut().and_then(|s| s.pop());
            let record = match &result {
                Ok(()) => (
                    json!({"task": label, "worker": w, "ok": true, "summary": summary}),
                    false,
                ),
                Err(e) => {
                    eprintln!("error: {label}: {e:#}");
                    let interrupted = crate::interrupted(e);
                    if interrupted || self.fail_fast {
                        self.stop.store(true, Ordering::SeqCst);
                    }
                    (
                        json!({"task": label, "worker": w, "ok": false, "error": format!("{e:#}"), "summary": summary}),
                        interrupted,
                    )
                }
            };
            self.results.lock().expect("results lock")[k] = Some(record);
        }
        shared.finish(validate)
    }
}

/// One task's scene, loaded and flattened with its BVH built (on its own thread, while
/// the worker's previous task renders).
fn load_task(a: &RenderArgs) -> Result<(crate::Input, CameraPick)> {
    let pick = CameraPick::parse(a.camera.as_deref())?;
    let mut input = crate::load_input(a.scene.as_deref(), &crate::gltf_options(a, &pick))?;
    // The BVH is built here too, off the render thread. (A scene too large for the
    // device is still refused before its upload.)
    let opts = crate::flatten_options(a);
    input.flat = Some(ashray::scene::flatten::FlatScene::from_scene_with(
        &input.scene,
        &opts,
    )?);
    Ok((input, pick))
}
