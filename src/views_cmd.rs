//! `ashray render` with many views: every camera of a glTF file, an orbit or a views
//! file, from one loaded scene, one BVH and one upload, one image per view; and the
//! frames of a glTF animation, each loaded, built and uploaded once for all its views.
//!
//! The loop, per view: point the flattened scene at the view's camera
//! (`FlatScene::set_camera`), render it from the buffers uploaded once
//! (`GpuRenderer::render_uploaded_with_aovs`, or the CPU reference), check the pixels,
//! write the image (and with `--aov` its AOVs, first) atomically, report one line. A
//! view that fails is reported and the others go on; an interrupt stops between views
//! (and between a view's tiles) and keeps the images already written, which are whole.
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use serde_json::json;

use ashray::batch::manifest::{self, Manifest};
use ashray::batch::naming::{self, Names};
use ashray::batch::shard::Shard;
use ashray::batch::transforms;
use ashray::batch::views::{self, Orbit};
use ashray::batch::View;
use ashray::render::aov::{AovRequest, AovSet, Aovs};
use ashray::render::gpu::{GpuRenderer, UploadedScene};
use ashray::render::{self, RenderSettings};
use ashray::scene::flatten::{FlatScene, Reposed};
use ashray::scene::Camera;

use crate::{Input, RenderArgs};

/// `--camera`: which of the file's cameras to render.
pub enum CameraPick {
    Default,
    List(Vec<usize>),
    All,
}

impl CameraPick {
    pub fn parse(arg: Option<&str>) -> Result<CameraPick> {
        let Some(arg) = arg.map(str::trim) else {
            return Ok(CameraPick::Default);
        };
        if arg.eq_ignore_ascii_case("all") {
            return Ok(CameraPick::All);
        }
        let list = arg
            .split(',')
            .map(|x| {
                x.trim().parse::<usize>().with_context(|| {
                    format!(
                        "--camera {arg}: give a camera index (from 0), a list such as 0,2 or `all`"
                    )
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(CameraPick::List(list))
    }

    /// The camera the loader places the scene around (the first asked for).
    pub fn first(&self) -> Option<usize> {
        match self {
            CameraPick::List(l) => l.first().copied(),
            _ => None,
        }
    }
}

/// Whether the render takes the many-view path: several views, or any option that
/// only it implements (a named output pattern, poses, resuming, sharding, a log).
pub fn many_views(a: &RenderArgs, pick: &CameraPick) -> bool {
    matches!(pick, CameraPick::All)
        || matches!(pick, CameraPick::List(l) if l.len() > 1)
        || a.orbit.is_some()
        || a.views.is_some()
        || a.transforms.is_some()
        || a.skip_existing
        || a.shard.is_some()
        || a.log.is_some()
        || a.fps.is_some()
        || a.frames.is_some()
        || !a.times.is_empty()
        || naming::has_view_placeholder(&a.output)
        || a.output.to_string_lossy().contains('{')
}

/// The scene's name for `{scene}`: the file's stem, or the built-in's name.
fn scene_name(arg: Option<&str>) -> String {
    match arg {
        None => ashray::scene::builtin::DEFAULT.to_string(),
        Some(s) => match s.strip_prefix("builtin:") {
            Some(n) => n.to_string(),
            None => Path::new(s)
                .file_stem()
                .map(|x| x.to_string_lossy().into_owned())
                .unwrap_or_else(|| s.to_string()),
        },
    }
}

/// One view to render: the view, its image size and output.
struct Job {
    view: View,
    /// Where the camera comes from: a glTF camera or the scene's own camera move with
    /// an animation, so they are taken again from each frame's scene.
    source: Source,
    /// The animation frame and its time; `None`: the rest pose.
    frame: Option<(usize, f32)>,
    /// The job's position in the whole list (frames × views): what shards split.
    index: usize,
    width: u32,
    height: u32,
    output: PathBuf,
    /// With `--aov`, the file its AOVs go to beside the image (`None`: no AOVs, or
    /// into the image's own OpenEXR file).
    aov_beside: Option<PathBuf>,
}

impl Job {
    /// Every file the view writes.
    fn files(&self) -> impl Iterator<Item = &Path> {
        std::iter::once(self.output.as_path()).chain(self.aov_beside.as_deref())
    }

    /// Whether the view is done: every file it writes exists.
    fn done(&self) -> bool {
        self.files().all(output_exists)
    }

    /// The file holding its AOVs, given that AOVs are written.
    fn aov_file(&self) -> &Path {
        self.aov_beside.as_deref().unwrap_or(&self.output)
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Source {
    Fixed,
    FileCamera(usize),
    SceneCamera,
}

/// The frames of `--fps`, `--frames` or `--times`: (frame number, time in seconds).
/// Empty: no animation is sampled (the rest pose).
fn frames(a: &RenderArgs, clip: Option<(f32, f32)>, scene: &str) -> Result<Vec<(usize, f32)>> {
    if a.fps.is_none() && a.frames.is_none() && a.times.is_empty() {
        return Ok(Vec::new());
    }
    let Some((start, end)) = clip else {
        bail!("--fps, --frames and --times sample an animation, and {scene} has none");
    };
    const MAX_FRAMES: usize = 1 << 20;
    if !a.times.is_empty() {
        if let Some(t) = a.times.iter().find(|t| !t.is_finite()) {
            bail!("--times: {t} is not a time in seconds");
        }
        return Ok(a.times.iter().copied().enumerate().collect());
    }
    let fps = a.fps.unwrap_or(24.0);
    if !(fps.is_finite() && fps > 0.0) {
        bail!("--fps {fps}: give a positive number of frames per second");
    }
    let (first, last) = match &a.frames {
        Some(r) => {
            let (x, y) = r
                .split_once("..")
                .with_context(|| format!("--frames {r}: write it as START..END, e.g. 0..120"))?;
            let parse = |v: &str| {
                v.trim_start_matches('=')
                    .trim()
                    .parse::<usize>()
                    .with_context(|| format!("--frames {r}: {v} is not a frame number"))
            };
            let (x, y) = (parse(x)?, parse(y)?);
            if y < x {
                bail!("--frames {r}: the end comes before the start");
            }
            (x, y)
        }
        None => (0, (((end - start) * fps) as f64 + 1e-4).floor() as usize),
    };
    if last - first >= MAX_FRAMES {
        bail!(
            "{} frames are more than the {MAX_FRAMES} one run renders",
            last - first + 1
        );
    }
    Ok((first..=last)
        .map(|f| (f, start + f as f32 / fps))
        .collect())
}

/// What a process keeps from one scene to the next: the Vulkan device and the renderer
/// with its compiled pipelines, and how many validation messages were already counted.
#[derive(Default)]
pub struct Shared {
    renderer: Option<GpuRenderer>,
    messages_seen: usize,
    /// `Some`: each scene's summary is kept here (for `ashray batch --json`) instead of
    /// printed.
    pub summaries: Option<Vec<serde_json::Value>>,
    /// No progress bar, a JSON line per view instead (workers sharing a terminal).
    pub no_bar: bool,
}

impl Shared {
    /// The renderer, created on first use on the device `a.dev` names (later scenes
    /// keep it).
    fn renderer(&mut self, a: &RenderArgs) -> Result<&mut GpuRenderer> {
        if self.renderer.is_none() {
            let ctx = crate::context_for(&a.dev)?;
            let r = if a.no_cache {
                GpuRenderer::new(ctx)?
            } else {
                GpuRenderer::with_disk_cache(ctx)?
            };
            self.renderer = Some(r);
        }
        Ok(self.renderer.as_mut().expect("created above"))
    }

    /// Fails if the validation layer reported anything since the last check.
    fn check_validation(&mut self, validate: bool) -> Result<()> {
        if let Some(r) = &self.renderer {
            self.messages_seen = crate::check_validation_since(
                &r.context().messages(),
                self.messages_seen,
                validate,
            )?;
        }
        Ok(())
    }

    /// Tears the device down, then fails if the validation layer reported anything
    /// not yet counted (messages from destruction count too).
    pub fn finish(self, validate: bool) -> Result<()> {
        let Some(r) = self.renderer else {
            return Ok(());
        };
        let messages = r.context().messages();
        drop(r);
        crate::check_validation_since(&messages, self.messages_seen, validate).map(|_| ())
    }
}

/// `ashray render` with many views: one scene, its device torn down at the end.
pub fn render_views(a: &RenderArgs, input: Input, pick: &CameraPick) -> Result<()> {
    let mut shared = Shared::default();
    let cancel = crate::interrupt_handler();
    let result = render_views_with(a, input, pick, &mut shared, &cancel);
    let torn_down = shared.finish(a.dev.validate);
    result.and(torn_down)
}

/// Renders the views of one scene on the device kept in `shared`, stopped by `cancel`.
pub fn render_views_with(
    a: &RenderArgs,
    input: Input,
    pick: &CameraPick,
    shared: &mut Shared,
    cancel: &ashray::render::control::Cancel,
) -> Result<()> {
    let scene_arg = a.scene.as_deref();
    crate::check_gltf_only_flags(a)?;
    crate::check_exposure(a.exposure)?;
    let aov_set = crate::aov_set(a)?;
    let Input {
        scene,
        warnings,
        cameras,
        frame,
        clip,
        flat: prebuilt,
    } = input;
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    if a.cpu {
        crate::warn_gpu_only_flags(a);
    }
    // Every frame of an animation is loaded in the rest pose's world frame, so one
    // request maps every view's AOVs back to the file's coordinates.
    let aov_request = aov_set.map(|set| AovRequest::new(set, frame));
    let base = RenderSettings {
        width: 1,
        height: 1,
        spp: a.spp,
        max_depth: a.max_depth,
        min_throughput: a.min_throughput,
        seed: a.seed,
        light_samples: a.light_samples,
        integrator: a.integrator,
    };
    base.validate()?;
    let default_fovy = a
        .fov
        .unwrap_or(if scene.camera.ortho_half_height.is_none() {
            scene.camera.fovy_deg
        } else {
            45.0
        });
    // Views from a file or the glTF cameras are read (and every pose checked) before
    // the BVH build; an orbit needs the built scene's bounds.
    let from_file = match &a.views {
        Some(path) => {
            let (w, h) = crate::image_size(a.width, a.height, scene.aspect_ratio);
            Some(views::read_file(
                path,
                &frame,
                default_fovy,
                w as f32 / h as f32,
            )?)
        }
        None => None,
    };
    let from_cameras = camera_views(pick, &cameras, scene_arg)?;
    if !a.cpu {
        let r = shared.renderer(a)?;
        ashray::render::gpu::check_scene_fits(&r.context().info, &scene)?;
    }
    let mut flat = match prebuilt {
        Some(f) => f,
        None => FlatScene::from_scene_with(&scene, &crate::flatten_options(a))?,
    };
    crate::use_bvh(&mut flat, a.bvh, a.cpu);
    let mut list = match (from_file, from_cameras, a.orbit) {
        (Some(v), _, _) | (None, Some(v), _) => v,
        (None, None, Some(count)) => {
            let bounds = flat
                .bounds()
                .context("--orbit: the scene has nothing with bounds to circle (planes only)")?;
            Orbit {
                count,
                elevations: if a.elevation.is_empty() {
                    vec![20.0]
                } else {
                    a.elevation.clone()
                },
                distance: a.distance,
                fovy_deg: a.fov.unwrap_or(45.0),
            }
            .views(bounds)?
        }
        (None, None, None) => vec![View {
            index: 0,
            label: "the scene's camera".into(),
            camera: scene.camera,
            aspect_ratio: scene.aspect_ratio,
        }],
    };
    for v in &mut list {
        v.camera = with_fov(v.camera, a);
    }
    let total = list.len();

    let shard = shard_of(a)?;
    let name = scene_name(scene_arg);
    let frame_list = frames(a, clip, scene_arg.unwrap_or("the scene"))?;
    // The views of each frame; without animation one pass at the rest pose.
    let passes: Vec<Option<(usize, f32)>> = if frame_list.is_empty() {
        vec![None]
    } else {
        frame_list.iter().copied().map(Some).collect()
    };
    let many_frames = passes.len() > 1;
    let sources: Vec<Source> = match (&a.views, pick, a.orbit) {
        (Some(_), _, _) | (None, CameraPick::Default, Some(_)) => vec![Source::Fixed; total],
        (None, CameraPick::All, _) => (0..total).map(Source::FileCamera).collect(),
        (None, CameraPick::List(l), _) => l.iter().copied().map(Source::FileCamera).collect(),
        (None, CameraPick::Default, None) => vec![Source::SceneCamera],
    };
    let mut names = Vec::with_capacity(passes.len() * total);
    for (p, pass) in passes.iter().enumerate() {
        for v in &list {
            let frame = pass.map_or(0, |f| f.0);
            names.push(Names {
                scene: &name,
                // `#` is the view index, or the frame number for the frames of one view,
                // or the running index for many views of many frames.
                number: match (many_frames, total > 1) {
                    (false, _) => v.index,
                    (true, false) => frame,
                    (true, true) => p * total + v.index,
                },
                view: v.index,
                frame,
            });
        }
    }
    let jobs_total = names.len();
    if jobs_total > 1
        && !naming::has_view_placeholder(&a.output)
        && !(many_frames && a.output.to_string_lossy().contains("{frame}") && total == 1)
    {
        bail!(
            "{jobs_total} images would all be written to {}: put # (or {{view}}, {{frame}}) in the output name (-o), e.g. rgb_####.png",
            a.output.display()
        );
    }
    let outputs = naming::outputs(&a.output, &names)?;
    drop(names);
    let mut jobs = Vec::with_capacity(jobs_total);
    let mut outputs = outputs.into_iter();
    for pass in &passes {
        for (view, source) in list.iter().zip(&sources) {
            let output = outputs.next().expect("one output per job");
            let (width, height) = crate::image_size(a.width, a.height, view.aspect_ratio);
            view.camera
                .basis(width, height)
                .with_context(|| format!("{}: invalid camera", view.label))?;
            jobs.push(Job {
                view: view.clone(),
                source: *source,
                frame: *pass,
                index: jobs.len(),
                width,
                height,
                aov_beside: aov_set.and_then(|_| ashray::output::aov_path(&output)),
                output,
            });
        }
    }
    if a.transforms.is_some() {
        if let Some(j) = jobs
            .iter()
            .find(|j| j.view.camera.ortho_half_height.is_some())
        {
            bail!(
                "--transforms describes pinhole cameras, and {} is orthographic: leave out \
                 --transforms or that view",
                j.view.label
            );
        }
    }
    let mine: Vec<&Job> = jobs.iter().filter(|j| shard.takes(j.index)).collect();
    check_outputs(&mine)?;
    write_manifests(a, shared, &mine)?;
    let (todo, skipped): (Vec<&Job>, Vec<&Job>) =
        mine.iter().partition(|j| !(a.skip_existing && j.done()));
    let frame_bytes = if a.cpu {
        render::cpu_bytes_per_pixel(a.f64) + if a.f64 { 12 } else { 0 }
    } else {
        render::GPU_BYTES_PER_PIXEL
    };
    let aov_bytes = if aov_request.is_some() {
        render::aov::AOV_BYTES_PER_PIXEL
    } else {
        0
    };
    for j in &todo {
        let s = RenderSettings {
            width: j.width,
            height: j.height,
            ..base
        };
        s.validate()?;
        render::check_host_memory(
            &s,
            frame_bytes + 24 + aov_bytes,
            "the image and its encoding",
        )?;
    }

    let mut log = match &a.log {
        Some(p) => Some(
            std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(p)
                .with_context(|| format!("{}: cannot open the log", p.display()))?,
        ),
        None => None,
    };
    let terminal = std::io::stderr().is_terminal();
    let bar = (terminal && !a.json && todo.len() > 1 && !shared.no_bar).then(|| {
        let b = indicatif::ProgressBar::new(todo.len() as u64).with_style(
            indicatif::ProgressStyle::with_template(
                "views {pos}/{len} {bar:40} {per_sec} [{elapsed} < {eta}]",
            )
            .expect("valid template"),
        );
        b.set_position(0);
        b
    });
    if !skipped.is_empty() {
        eprintln!(
            "{} of {} views skipped: their outputs exist (--skip-existing)",
            skipped.len(),
            mine.len()
        );
    }

    let wall = Instant::now();
    let mut renderer = if a.cpu {
        Renderer::Cpu { f64: a.f64 }
    } else {
        let r = shared.renderer(a)?;
        r.progress = todo.len() == 1;
        r.cancel = cancel.clone();
        r.specialize = !a.full_pipeline;
        Renderer::Gpu { r, uploaded: None }
    };
    let mut done = 0usize;
    let mut failed: Vec<(usize, String)> = Vec::new();
    let mut device = String::new();
    let mut interrupted = false;
    // The frame whose scene `flat` holds (`None`: the rest pose loaded before), and
    // that frame's cameras.
    let mut loaded: Option<(usize, f32)> = None;
    // The camera each job was rendered with (a moving camera differs from its rest pose).
    let mut rendered_cameras: std::collections::HashMap<usize, Camera> = Default::default();
    let mut frame_scene = (scene.camera, cameras.clone());
    // Frames whose top-level BVH was refitted, and those flattened anew (the first,
    // and any that `repose` refused, with its reasons).
    let (mut frames_refitted, mut frames_built) = (0usize, 0usize);
    // Their time: BVH builds; reposing, refits and in-place updates.
    let (mut build_ms, mut refit_ms) = (0.0f64, 0.0f64);
    let mut rebuild_reasons = std::collections::BTreeSet::new();
    for j in &todo {
        let start = Instant::now();
        let s = RenderSettings {
            width: j.width,
            height: j.height,
            ..base
        };
        // A new frame: the scene is loaded at its time. After the first frame only
        // placements, lights and cameras move (an animated mesh is instanced), so the
        // flat scene is reposed, its top-level BVH refitted and the device's copy
        // updated in place; anything else is flattened and uploaded anew.
        if let Some((number, time)) = j.frame.filter(|_| j.frame != loaded) {
            let mut opts = crate::gltf_options(a, pick);
            opts.time = Some(time);
            opts.world = Some(frame);
            // The textures do not move: the previous frame's are taken, not decoded.
            opts.reuse_textures = Some(flat.textures.clone());
            let first_frame = loaded.is_none();
            let next = crate::load_input(scene_arg, &opts)
                .and_then(|i| {
                    let t0 = Instant::now();
                    let refitted = !first_frame
                        && match flat.repose(&i.scene)? {
                            Reposed::Refitted => renderer.update_upload(&flat),
                            Reposed::Rebuild(why) => {
                                rebuild_reasons.insert(why);
                                false
                            }
                        };
                    if refitted {
                        refit_ms += t0.elapsed().as_secs_f64() * 1e3;
                    } else {
                        flat = FlatScene::from_scene_with(&i.scene, &crate::flatten_options(a))?;
                        crate::use_bvh(&mut flat, a.bvh, a.cpu);
                        build_ms += flat.bvh_stats.build_ms;
                        renderer.forget_upload();
                    }
                    Ok((refitted, i))
                })
                .with_context(|| format!("frame {number} (t = {time} s)"));
            match next {
                Ok((refitted, i)) => {
                    if refitted {
                        frames_refitted += 1;
                    } else {
                        frames_built += 1;
                    }
                    frame_scene = (i.scene.camera, i.cameras);
                    loaded = j.frame;
                }
                Err(e) => {
                    // `flat` may be half reposed: the next frame is flattened anew.
                    loaded = None;
                    let msg = format!("{e:#}");
                    eprintln!("error: {msg}");
                    failed.push((j.index, msg));
                    if a.fail_fast {
                        break;
                    }
                    continue;
                }
            }
        }
        let mut camera = match j.source {
            Source::Fixed => j.view.camera,
            Source::SceneCamera => frame_scene.0,
            Source::FileCamera(i) => frame_scene.1.get(i).map_or(j.view.camera, |c| c.camera),
        };
        // A camera taken from the frame's scene has the file's field of view.
        if j.source != Source::Fixed {
            camera = with_fov(camera, a);
        }
        let result = render_one(
            &mut renderer,
            &mut flat,
            &camera,
            &s,
            aov_request.as_ref(),
            cancel,
            todo.len() == 1,
        )
        .and_then(|(img, aovs, dev)| {
            if let Some(bad) = img
                .pixels
                .iter()
                .position(|p| !p.iter().all(|c| c.is_finite()))
            {
                bail!(
                    "internal error: pixel {bad} is not finite; please report this scene and view"
                );
            }
            cancel.check()?;
            ashray::output::write_image_and_aovs(&img, aovs.as_ref(), &j.output, a.exposure)?;
            Ok(dev)
        });
        let ms = start.elapsed().as_secs_f64() * 1e3;
        let frame_number = j.frame.map(|f| f.0);
        let mut line = match &result {
            Ok(dev) => {
                done += 1;
                device.clone_from(dev);
                rendered_cameras.insert(j.index, camera);
                json!({"view": j.view.index, "frame": frame_number, "output": j.output, "ms": ms,
                       "done": done, "of": todo.len()})
            }
            Err(e) => {
                if crate::interrupted(e) {
                    interrupted = true;
                    break;
                }
                let msg = match j.frame {
                    Some((f, _)) => format!("{}, frame {f}: {e:#}", j.view.label),
                    None => format!("{}: {e:#}", j.view.label),
                };
                eprintln!("error: view {}: {msg}", j.view.index);
                failed.push((j.index, msg.clone()));
                json!({"view": j.view.index, "frame": frame_number, "output": j.output, "ms": ms,
                       "error": msg})
            }
        };
        if aov_request.is_some() {
            line["aov"] = json!(j.aov_file());
        }
        if let Some(f) = &mut log {
            writeln!(f, "{line}").with_context(|| "writing the --log file")?;
        }
        match &bar {
            Some(b) => b.inc(1),
            None if !a.json || a.log.is_none() => eprintln!("{line}"),
            None => {}
        }
        if a.fail_fast && !failed.is_empty() {
            break;
        }
    }
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let wall_s = wall.elapsed().as_secs_f64();
    let upload_ms = match &renderer {
        Renderer::Gpu { uploaded, .. } => uploaded.as_ref().map(|u| u.upload_ms()),
        Renderer::Cpu { .. } => None,
    };
    // The scene's buffers go now; the device stays for the next scene.
    drop(renderer);

    // The poses of every view of this shard whose outputs exist, rendered now or
    // skipped as done before.
    if let Some(path) = &a.transforms {
        let depth = aov_set.is_some_and(|s| s.contains(ashray::render::aov::Aov::Depth));
        write_transforms(path, &mine, &rendered_cameras, depth, &frame)?;
    }

    let views_per_s = done as f64 / wall_s.max(1e-9);
    let summary = json!({
                "scene": scene.name,
                "views": total,
                "shard": format!("{}/{}", shard.index, shard.count),
                "this_shard": mine.len(),
                "rendered": done,
                "skipped": skipped.len(),
                "failed": failed.len(),
                "failures": failed.iter().map(|f| json!({"view": f.0, "error": f.1})).collect::<Vec<_>>(),
                "interrupted": interrupted,
                "wall_s": wall_s,
                "views_per_s": views_per_s,
                "upload_ms": upload_ms,
                "frames_refitted": frames_refitted,
                "frames_built": frames_built,
                "frames_build_ms": build_ms,
                "frames_refit_ms": refit_ms,
                "rebuild_reasons": rebuild_reasons,
                "device": device,
                "width": jobs.first().map(|j| j.width),
                "height": jobs.first().map(|j| j.height),
                "spp": a.spp,
                "max_depth": a.max_depth,
                "aov": aov_set.map(|s| s.to_string()),
    });
    if let Some(list) = &mut shared.summaries {
        list.push(summary);
    } else if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!(
            "{}: {done} of {} views rendered in {wall_s:.2} s ({views_per_s:.2} views/s), {} skipped, {} failed{}{}",
            scene.name,
            mine.len(),
            skipped.len(),
            failed.len(),
            if shard == Shard::ALL { String::new() } else { format!(" (shard {}/{} of {total} views)", shard.index, shard.count) },
            if frames_refitted + frames_built > 1 {
                format!("; {frames_built} frame(s) built, {frames_refitted} refitted")
            } else {
                String::new()
            }
        );
    }
    shared.check_validation(a.dev.validate)?;
    if interrupted {
        return Err(ashray::render::control::Interrupted).with_context(|| {
            format!(
                "stopped after {done} of {} views (the images written are whole)",
                todo.len()
            )
        });
    }
    if !failed.is_empty() {
        bail!(
            "{} of {} views failed (first: view {}: {})",
            failed.len(),
            todo.len(),
            failed[0].0,
            failed[0].1
        );
    }
    Ok(())
}

/// The views of `--camera all` or a list (`None` without one): the glTF file's camera
/// nodes, in traversal order, numbered in the order asked for.
fn camera_views(
    pick: &CameraPick,
    cameras: &[ashray::scene::gltf::FileCamera],
    scene_arg: Option<&str>,
) -> Result<Option<Vec<View>>> {
    Ok(match pick {
        CameraPick::Default => None,
        CameraPick::All | CameraPick::List(_) => {
            let idx: Vec<usize> = match pick {
                CameraPick::List(l) => l.clone(),
                _ => (0..cameras.len()).collect(),
            };
            if idx.is_empty() {
                bail!(
                    "--camera all: {} has no cameras (try --orbit N)",
                    scene_arg.unwrap_or("the scene")
                );
            }
            let mut list = Vec::with_capacity(idx.len());
            for (k, &i) in idx.iter().enumerate() {
                let c = cameras.get(i).with_context(|| {
                    format!("--camera {i}: the scene has {} camera(s)", cameras.len())
                })?;
                list.push(View {
                    index: k,
                    label: match &c.name {
                        Some(n) => format!("camera {i} ({n})"),
                        None => format!("camera {i}"),
                    },
                    camera: c.camera,
                    aspect_ratio: c.aspect_ratio,
                });
            }
            Some(list)
        }
    })
}

/// This process's share of the whole list: `--shard I/N`, else the cluster's
/// variables (Slurm's array, a Kubernetes Indexed Job; said when used), else all.
fn shard_of(a: &RenderArgs) -> Result<Shard> {
    Ok(match &a.shard {
        Some(s) => Shard::parse(s)?,
        None => match Shard::from_env(|k| std::env::var(k).ok())? {
            Some((s, why)) => {
                eprintln!("{why}");
                s
            }
            None => Shard::ALL,
        },
    })
}

/// Checks every output before rendering: its format, and that its folder (created if
/// missing) takes a new file; the AOV file beside it too.
fn check_outputs(jobs: &[&Job]) -> Result<()> {
    for j in jobs {
        ashray::output::Format::of(&j.output)?;
        if let Some(dir) = j.output.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("{}: cannot create the folder", dir.display()))?;
        }
        for f in j.files() {
            ashray::output::check_writable(f)?;
        }
    }
    Ok(())
}

/// The manifest in each folder that receives images: a resumed run must not mix
/// images made with other settings into it (refused when they differ).
fn write_manifests(a: &RenderArgs, shared: &mut Shared, jobs: &[&Job]) -> Result<()> {
    let manifest = manifest_for(a, shared)?;
    let mut dirs: Vec<&Path> = jobs
        .iter()
        .map(|j| j.output.parent().unwrap_or(Path::new("")))
        .collect();
    dirs.sort();
    dirs.dedup();
    for dir in dirs {
        let dir = if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        };
        manifest::check_and_write(dir, &manifest, a.skip_existing)?;
    }
    Ok(())
}

/// `--transforms`: the poses of every view of this shard whose image exists, rendered
/// now or skipped as done before (`rendered`: the camera each job now rendered was
/// given; a moving camera differs from its rest pose), with `depth_file_path` when the
/// depth AOV is written.
fn write_transforms(
    path: &Path,
    jobs: &[&Job],
    rendered: &std::collections::HashMap<usize, Camera>,
    depth: bool,
    frame: &ashray::scene::WorldFrame,
) -> Result<()> {
    let written: Vec<&Job> = jobs.iter().copied().filter(|j| j.done()).collect();
    // A camera that moves with the animation is known only for the jobs rendered
    // now; skipped ones of those are left out, and said.
    let mut unknown = 0;
    let frames: Vec<transforms::Frame> = written
        .iter()
        .filter_map(|j| {
            let camera = match (j.source, rendered.get(&j.index)) {
                (_, Some(c)) => c,
                (Source::Fixed, None) => &j.view.camera,
                (_, None) if j.frame.is_none() => &j.view.camera,
                _ => {
                    unknown += 1;
                    return None;
                }
            };
            Some(transforms::Frame {
                camera,
                width: j.width,
                height: j.height,
                image: &j.output,
                time: j.frame.map(|f| f.1),
                depth: depth.then(|| j.aov_file()),
            })
        })
        .collect();
    if unknown > 0 {
        eprintln!(
            "warning: --transforms: {unknown} skipped image(s) of animated cameras are not \
             listed (their pose is known only when rendered)"
        );
    }
    if !frames.is_empty() {
        let dir = path.parent().unwrap_or(Path::new(""));
        let doc = transforms::document(&frames, frame, dir)?;
        ashray::output::write_file(path, serde_json::to_string_pretty(&doc)?.as_bytes())?;
    }
    Ok(())
}

/// `camera` with `--fov`, which applies to every pinhole view whose field of view no
/// views file set: once to the list (whose poses are checked up front and written for
/// skipped views), and again to a camera a frame's scene gives anew (an animated one).
fn with_fov(camera: Camera, a: &RenderArgs) -> Camera {
    match a.fov {
        Some(fov) if a.views.is_none() && camera.ortho_half_height.is_none() => Camera {
            fovy_deg: fov,
            ..camera
        },
        _ => camera,
    }
}

/// The manifest of this render: what must agree for images to be mixed in a folder.
fn manifest_for(a: &RenderArgs, shared: &mut Shared) -> Result<Manifest> {
    let scene = a
        .scene
        .clone()
        .unwrap_or_else(|| format!("builtin:{}", ashray::scene::builtin::DEFAULT));
    let scene_sha256 = if scene.starts_with("builtin:") {
        None
    } else {
        Some(manifest::sha256_file(Path::new(&scene))?)
    };
    let views = json!({
        "camera": a.camera,
        "orbit": a.orbit,
        "elevation": a.elevation,
        "distance": a.distance,
        "views_file": a.views.as_ref().map(|p| manifest::sha256_file(p)).transpose()?,
        "fov": a.fov,
        "fps": a.fps,
        "frames": a.frames,
        "times": a.times,
        "animation": a.animation,
    });
    let mut settings = json!({
        "width": a.width,
        "height": a.height,
        "spp": a.spp,
        "max_depth": a.max_depth,
        "min_throughput": a.min_throughput,
        "integrator": a.integrator,
        "seed": a.seed,
        "light_samples": a.light_samples,
        "exposure": a.exposure,
        "headlight": a.headlight,
        "scene_index": a.scene_index,
        "backend": if a.f64 { "cpu-f64" } else if a.cpu { "cpu" } else { "vulkan" },
    });
    // Images with and without AOVs (or with others) must not mix either; left out when
    // there are none, so that folders made before AOVs existed still match.
    if let Some(set) = &a.aov {
        let set = AovSet::parse(set).map_err(anyhow::Error::msg)?;
        settings["aov"] = json!(set.to_string());
    }
    let device = if a.cpu {
        "CPU reference".to_string()
    } else {
        shared.renderer(a)?.context().info.name.clone()
    };
    Ok(Manifest {
        ashray: env!("CARGO_PKG_VERSION").to_string(),
        scene,
        scene_sha256,
        settings,
        views,
        device,
    })
}

/// A finished output: a non-empty regular file (outputs are renamed into place whole,
/// so one that exists is complete).
fn output_exists(p: &Path) -> bool {
    std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.len() > 0)
}

impl Renderer<'_> {
    /// Drops the uploaded scene: the next view uploads the scene it is given.
    fn forget_upload(&mut self) {
        if let Renderer::Gpu { uploaded, .. } = self {
            *uploaded = None;
        }
    }

    /// Brings the uploaded scene (if any) up to date with a reposed `flat` in place;
    /// `false` when that failed and the scene must be uploaded anew.
    fn update_upload(&mut self, flat: &FlatScene) -> bool {
        match self {
            Renderer::Gpu {
                r,
                uploaded: Some(u),
            } => r.update_uploaded(u, flat).is_ok(),
            _ => true,
        }
    }
}

enum Renderer<'a> {
    Gpu {
        r: &'a mut GpuRenderer,
        /// Uploaded on the first view, reused by the others.
        uploaded: Option<Box<UploadedScene>>,
    },
    Cpu {
        f64: bool,
    },
}

/// Renders one view, with the AOVs `aov` asks for; returns the image, the AOVs and
/// the device's name.
fn render_one(
    renderer: &mut Renderer,
    flat: &mut FlatScene,
    camera: &Camera,
    s: &RenderSettings,
    aov: Option<&AovRequest>,
    cancel: &ashray::render::control::Cancel,
    progress: bool,
) -> Result<(render::Image, Option<Aovs>, String)> {
    flat.set_camera(*camera);
    let f64 = match renderer {
        Renderer::Gpu { r, uploaded, .. } => {
            if uploaded.is_none() {
                *uploaded = Some(Box::new(r.upload(flat, s)?));
            }
            let u = uploaded.as_ref().expect("uploaded above");
            let (img, aovs, st, _) = r.render_uploaded_with_aovs(flat, s, u, aov)?;
            return Ok((img, aovs, st.device));
        }
        Renderer::Cpu { f64 } => *f64,
    };
    let (img, aovs, st) = render::render_cpu_image(flat, s, f64, aov, cancel, progress)?;
    Ok((img, aovs, st.device))
}
