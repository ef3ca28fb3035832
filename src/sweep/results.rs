//! Collecting a sweep's finished points: `results.csv`, `results.md`, the plots and the wall spectra.

use super::*;

/// One row of results.csv.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ResultRow {
    pub id: String,
    pub seed: Option<u64>,
    pub inputs: Vec<(String, String)>,
    pub status: String,
    pub error: String,
    pub circulation: f64,
    pub rollover: f64,
    /// CG displacement amplitude x, y, z [m] and tilt amplitude x, y [rad] (first harmonic).
    pub amplitude: [f64; 5],
    /// Wall impacts counted over the spin, and their mean normal speed [m/s].
    pub wall_impacts: f64,
    pub impact_speed_mean: f64,
    /// Wall impact speed's median and 90th percentile [m/s]; wall contacts' normal force (by contact
    /// time) median, 90th and 99th percentile [N] (`summary.json` machine.wall_impacts).
    pub impact_speed_p50: f64,
    pub impact_speed_p90: f64,
    pub normal_force_p50: f64,
    pub normal_force_p90: f64,
    pub normal_force_p99: f64,
    /// The point's time step [s] and steps (every stage the point ran: fill or re-settle, and spin).
    pub dt: f64,
    pub steps: f64,
    pub wall_seconds: f64,
    pub particle_steps_per_second: f64,
    /// Each accounted surface's summary (summary.json `surfaces`), by name.
    pub surfaces: Vec<(String, serde_json::Value)>,
}

/// The surface metrics results.csv carries per surface (summary.json's names; any numeric one of those
/// can be plotted as `plot = "NAME.METRIC"`).
const SURFACE_COLUMNS: [&str; 8] = [
    "impact_energy_per_area_j_m2",
    "sliding_work_per_area_j_m2",
    "mean_pressure_pa",
    "energy_per_area_cov",
    "low_intensity_area_fraction",
    "wear_volume_m3",
    "impact_power_w",
    "sliding_power_w",
];

impl ResultRow {
    /// A surface metric, `NAME.METRIC` (NaN where the point has none).
    fn surface_metric(&self, name_metric: &str) -> f64 {
        let Some((name, metric)) = name_metric.split_once('.') else { return f64::NAN };
        self.surfaces.iter().find(|(n, _)| n == name).and_then(|(_, v)| v[metric].as_f64()).unwrap_or(f64::NAN)
    }
}

/// Gathers every finished point into results.csv, results.md and (feature `plots`) results.png.
pub fn collect(dir: &Path) -> Result<Vec<ResultRow>> {
    collect_plotting(dir, &[])
}

/// [`collect`], and each of `plots` (an output as the sweep file's `plot` names it) to
/// `results_OUTPUT.png`.
pub fn collect_plotting(dir: &Path, plots: &[String]) -> Result<Vec<ResultRow>> {
    let rows = collect_rows(dir)?;
    let plan = Plan::read(dir)?;
    if let Some(x_key) = plan.keys.first() {
        for output in plots {
            let file = format!("results_{}.png", output.replace(|c: char| !c.is_ascii_alphanumeric() && c != '_', "-"));
            plot(&dir.join(file), &plan, &rows, x_key, plan.keys.get(1), output)?;
        }
    }
    Ok(rows)
}

pub(super) fn collect_rows(dir: &Path) -> Result<Vec<ResultRow>> {
    let plan = Plan::read(dir)?;
    let mut rows = Vec::new();
    for p in &plan.points {
        let pd = dir.join("points").join(&p.id);
        let mut r = ResultRow { id: p.id.clone(), seed: p.seed, inputs: p.inputs.clone(), status: "not run".into(), ..Default::default() };
        if let Ok(t) = std::fs::read_to_string(pd.join("summary.json")) {
            let v: serde_json::Value =
                serde_json::from_str(&t).map_err(|e| bad("summary.json", pd.display(), e.to_string(), "rerun the point (delete its folder)"))?;
            r.status = v["status"].as_str().unwrap_or("?").into();
            r.error = v["error"].as_str().unwrap_or("").lines().next().unwrap_or("").into();
            r.wall_seconds = v["wall_seconds"].as_f64().unwrap_or(0.0);
            r.particle_steps_per_second = v["particle_steps_per_second"].as_f64().unwrap_or(0.0);
            let m = &v["machine"];
            // period averages exist only when the run's second half held a whole shaft period
            let averaged = m["periods_averaged"].as_u64().unwrap_or(0) > 0;
            let get = |x: &serde_json::Value| x.as_f64().filter(|_| averaged).unwrap_or(f64::NAN);
            r.circulation = get(&m["circulation"]);
            r.rollover = get(&m["rollover"]);
            for k in 0..5 {
                r.amplitude[k] = get(&m["amplitude"][k]);
            }
            r.wall_impacts = m["wall_impacts"]["impacts"].as_f64().unwrap_or(f64::NAN);
            r.impact_speed_mean = m["wall_impacts"]["impact_speed_mean"].as_f64().unwrap_or(f64::NAN);
            let impacts = |k: &str| m["wall_impacts"][k].as_f64().unwrap_or(f64::NAN);
            (r.impact_speed_p50, r.impact_speed_p90) = (impacts("impact_speed_p50"), impacts("impact_speed_p90"));
            (r.normal_force_p50, r.normal_force_p90, r.normal_force_p99) =
                (impacts("normal_force_p50"), impacts("normal_force_p90"), impacts("normal_force_p99"));
            r.dt = v["dt"].as_f64().unwrap_or(f64::NAN);
            r.steps = v["steps"].as_f64().unwrap_or(f64::NAN);
            if let Some(list) = v["surfaces"].as_array() {
                r.surfaces = list.iter().map(|x| (x["name"].as_str().unwrap_or("?").to_string(), x.clone())).collect();
            }
        } else if let Ok(t) = std::fs::read_to_string(pd.join("failed.json")) {
            let v: serde_json::Value = serde_json::from_str(&t).unwrap_or_default();
            r.status = "failed".into();
            r.error = v["error"].as_str().unwrap_or("").lines().last().unwrap_or("").into();
            r.wall_seconds = v["wall_seconds"].as_f64().unwrap_or(0.0);
        }
        rows.push(r);
    }
    write_results(dir, &plan, &rows)?;
    write_spectra(dir, &plan)?;
    Ok(rows)
}

/// One histogram of `summary.json`'s machine.wall_impacts.spectra: its lowest edge and counts.
pub(super) fn spectrum(v: &serde_json::Value, edge: &str, counts: &str) -> Option<(f64, Vec<u64>)> {
    let s = &v["machine"]["wall_impacts"]["spectra"];
    Some((s[edge].as_f64()?, s[counts].as_array()?.iter().map(|c| c.as_u64().unwrap_or(0)).collect()))
}

/// The wall's impact-speed and normal-force spectra of every completed point, the seeds of one set of
/// inputs pooled: `spectra.csv` (each bin's edges, count and fraction of the set's total) and, with the
/// `plots` feature, `spectra.png` (the fractions on log axes, a line per set of inputs).
pub(super) fn write_spectra(dir: &Path, plan: &Plan) -> Result<()> {
    const QUANTITIES: [(&str, &str, &str, &str); 2] = [
        ("impact_speed_m_s", "impact_speed_lowest_edge_m_s", "impact_speed_counts", "wall impact speed [m/s]"),
        ("normal_force_n", "normal_force_lowest_edge_n", "normal_force_counts", "wall contact normal force [N]"),
    ];
    // per set of inputs, per quantity: (lowest edge, pooled counts)
    type Spectra = Vec<(f64, Vec<u64>)>;
    let mut sets: Vec<(Vec<(String, String)>, Spectra)> = Vec::new();
    for p in &plan.points {
        let Ok(text) = std::fs::read_to_string(dir.join("points").join(&p.id).join("summary.json")) else { continue };
        let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else { continue };
        let Some(found) = QUANTITIES.iter().map(|q| spectrum(&v, q.1, q.2)).collect::<Option<Vec<_>>>() else { continue };
        if v["status"] != "completed" {
            continue;
        }
        match sets.iter_mut().find(|s| s.0 == p.inputs) {
            Some(set) => {
                for ((_, pooled), (_, counts)) in set.1.iter_mut().zip(&found) {
                    pooled.iter_mut().zip(counts).for_each(|(a, b)| *a += b);
                }
            }
            None => sets.push((p.inputs.clone(), found)),
        }
    }
    let mut csv = String::from("inputs,quantity,bin_low,bin_high,count,fraction\n");
    let per_decade = 10.0;
    let mut panels: Vec<crate::study::plot::Panel> = QUANTITIES
        .iter()
        .map(|q| crate::study::plot::Panel {
            title: q.3.to_string(),
            x_label: q.3.to_string(),
            y_label: if q.0.starts_with("impact") { "fraction of impacts per bin".into() } else { "fraction of contact time per bin".into() },
            series: Vec::new(),
            slopes: false,
        })
        .collect();
    // a key by its last segment where that names it alone ("young_modulus"), a number in short form
    let short = |k: &str| {
        let last = k.rsplit('.').next().unwrap_or(k);
        if plan.keys.iter().filter(|o| o.rsplit('.').next() == Some(last)).count() == 1 { last.to_string() } else { k.to_string() }
    };
    let number = |v: &str| match v.parse::<f64>() {
        Ok(x) if x != 0.0 && !(1e-3..1e4).contains(&x.abs()) => format!("{x:e}"),
        Ok(x) => format!("{x}"),
        Err(_) => v.to_string(),
    };
    let label = |inputs: &[(String, String)]| inputs.iter().map(|(k, v)| format!("{}={}", short(k), number(v))).collect::<Vec<_>>().join(" ");
    for (inputs, found) in &sets {
        for (q, ((lo, counts), panel)) in QUANTITIES.iter().zip(found.iter().zip(&mut panels)) {
            let total: u64 = counts.iter().sum();
            let mut points = Vec::new();
            for (k, &c) in counts.iter().enumerate() {
                let (a, b) = (lo * 10f64.powf(k as f64 / per_decade), lo * 10f64.powf((k + 1) as f64 / per_decade));
                let fraction = if total > 0 { c as f64 / total as f64 } else { 0.0 };
                let _ = writeln!(csv, "\"{}\",{},{a:e},{b:e},{c},{fraction:e}", label(inputs), q.0);
                if c > 0 {
                    points.push(((a * b).sqrt(), fraction));
                }
            }
            panel.series.push(crate::study::plot::Series { label: label(inputs), points });
        }
    }
    let path = dir.join("spectra.csv");
    std::fs::write(&path, csv).map_err(|source| Error::Output { path, source })?;
    let names: Vec<String> = sets.iter().map(|s| label(&s.0)).collect();
    let legend: Vec<&str> = names.iter().map(String::as_str).collect();
    if !sets.is_empty() {
        crate::study::plot::loglog_panels(&dir.join("spectra.png"), "wall spectra (seeds pooled)", &legend, &panels, 2)?;
    }
    Ok(())
}

pub(super) fn write_results(dir: &Path, plan: &Plan, rows: &[ResultRow]) -> Result<()> {
    let mut csv = String::from("id,seed");
    for k in &plan.keys {
        let _ = write!(csv, ",{k}");
    }
    csv.push_str(",status,circulation_m_s,rollover_m_s,amp_x_m,amp_y_m,amp_z_m,tilt_x_rad,tilt_y_rad,wall_impacts,impact_speed_mean_m_s,wall_seconds,particle_steps_per_second");
    csv.push_str(",impact_speed_p50_m_s,impact_speed_p90_m_s,normal_force_p50_n,normal_force_p90_n,normal_force_p99_n,dt_s,steps");
    // the surfaces of the first point that has any (every point runs the same scene's walls)
    let surface_names: Vec<String> = rows.iter().find(|r| !r.surfaces.is_empty()).map(|r| r.surfaces.iter().map(|s| s.0.clone()).collect()).unwrap_or_default();
    for n in &surface_names {
        for m in SURFACE_COLUMNS {
            let _ = write!(csv, ",{n}.{m}");
        }
    }
    csv.push_str(",error\n");
    let mut md = format!(
        "# Sweep results\n\n`{}` over `{}`; {} points. Circulation and roll-over: averages over the whole shaft periods of the run's second half [mm/s] (NaN when it holds none); amplitudes: first harmonic at the shaft speed.\n\n| id | seed |",
        plan.sweep_file.display(),
        plan.base.display(),
        rows.len()
    );
    for k in &plan.keys {
        let _ = write!(md, " {k} |");
    }
    md.push_str(" status | circulation [mm/s] | roll-over [mm/s] | CG x, y, z [mm] | tilt x, y [mrad] | wall s | error |\n|---|---|");
    for _ in &plan.keys {
        md.push_str("---|");
    }
    md.push_str("---|---|---|---|---|---|---|\n");
    for r in rows {
        let seed = r.seed.map(|s| s.to_string()).unwrap_or_default();
        let _ = write!(csv, "{},{}", r.id, seed);
        let _ = write!(md, "| {} | {} |", r.id, seed);
        for (_, v) in &r.inputs {
            let _ = write!(csv, ",{}", v.replace(',', ";"));
            let _ = write!(md, " {v} |");
        }
        let a = r.amplitude;
        let _ = write!(
            csv,
            ",{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:.3},{:e}",
            r.status, r.circulation, r.rollover, a[0], a[1], a[2], a[3], a[4], r.wall_impacts, r.impact_speed_mean, r.wall_seconds, r.particle_steps_per_second
        );
        let _ = write!(
            csv,
            ",{:e},{:e},{:e},{:e},{:e},{:e},{}",
            r.impact_speed_p50, r.impact_speed_p90, r.normal_force_p50, r.normal_force_p90, r.normal_force_p99, r.dt, r.steps
        );
        for n in &surface_names {
            for m in SURFACE_COLUMNS {
                let _ = write!(csv, ",{:e}", r.surface_metric(&format!("{n}.{m}")));
            }
        }
        let _ = writeln!(csv, ",\"{}\"", r.error.replace('"', "'"));
        let _ = writeln!(
            md,
            " {} | {:.1} | {:.1} | {:.3}, {:.3}, {:.3} | {:.2}, {:.2} | {:.1} | {} |",
            r.status,
            r.circulation * 1e3,
            r.rollover * 1e3,
            a[0] * 1e3,
            a[1] * 1e3,
            a[2] * 1e3,
            a[3] * 1e3,
            a[4] * 1e3,
            r.wall_seconds,
            r.error
        );
    }
    let save = |name: &str, text: &str| std::fs::write(dir.join(name), text).map_err(|source| Error::Output { path: dir.join(name), source });
    save("results.csv", &csv)?;
    save("results.md", &md)?;
    if let Some(x_key) = plan.keys.first() {
        let output = plan.plot.clone().unwrap_or_else(|| "circulation".into());
        plot(&dir.join("results.png"), plan, rows, x_key, plan.keys.get(1), &output)?;
    }
    Ok(())
}

/// An output [mm/s or mm, or a surface metric's unit] against the first varied key, one line per value
/// of the second: the mean over seeds, with a bar from the lowest to the highest seed.
pub(super) fn plot(path: &Path, plan: &Plan, rows: &[ResultRow], x_key: &str, series_key: Option<&String>, output: &str) -> Result<()> {
    let value = |r: &ResultRow| -> Option<f64> {
        let v = match output {
            "circulation" => r.circulation * 1e3,
            "rollover" => r.rollover * 1e3,
            "amp_x" => r.amplitude[0] * 1e3,
            "amp_z" => r.amplitude[2] * 1e3,
            "tilt_x" => r.amplitude[3] * 1e3,
            "impact_speed_mean" => r.impact_speed_mean,
            "impact_speed_p50" => r.impact_speed_p50,
            "impact_speed_p90" => r.impact_speed_p90,
            "normal_force_p50" => r.normal_force_p50,
            "normal_force_p90" => r.normal_force_p90,
            "normal_force_p99" => r.normal_force_p99,
            o if o.contains('.') => r.surface_metric(o),
            _ => return None,
        };
        v.is_finite().then_some(v)
    };
    let input = |r: &ResultRow, k: &str| r.inputs.iter().find(|(key, _)| key == k).map(|(_, v)| v.clone());
    let mut groups: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    let mut ranges: Vec<Vec<(f64, f64, f64)>> = Vec::new();
    for r in rows.iter().filter(|r| r.status == "completed") {
        let (Some(x), Some(y)) = (input(r, x_key).and_then(|v| v.parse::<f64>().ok()), value(r)) else { continue };
        let label = series_key.and_then(|k| input(r, k).map(|v| format!("{k} = {v}"))).unwrap_or_else(|| output.to_string());
        match groups.iter_mut().find(|g| g.0 == label) {
            Some(g) => g.1.push((x, y)),
            None => groups.push((label, vec![(x, y)])),
        }
    }
    for g in &mut groups {
        g.1.sort_by(|a, b| a.0.total_cmp(&b.0));
        // repeats over seeds: the mean at each x, and the range
        let mut merged: Vec<(f64, f64, usize, f64, f64)> = Vec::new();
        for &(x, y) in &g.1 {
            match merged.last_mut() {
                Some(m) if m.0 == x => {
                    m.1 += y;
                    m.2 += 1;
                    m.3 = m.3.min(y);
                    m.4 = m.4.max(y);
                }
                _ => merged.push((x, y, 1, y, y)),
            }
        }
        g.1 = merged.iter().map(|&(x, y, n, _, _)| (x, y / n as f64)).collect();
        ranges.push(merged.iter().map(|&(x, _, _, lo, hi)| (x, lo, hi)).collect());
    }
    let unit = if output.contains('.') {
        // a surface metric's unit is its name's suffix
        match output.rsplit('_').next().unwrap_or("") {
            "m2" => "J/m^2",
            "pa" => "Pa",
            "w" => "W",
            "m3" => "m^3",
            "j" => "J",
            _ => "-",
        }
    } else if output.starts_with("tilt") {
        "mrad"
    } else if output.starts_with("amp") {
        "mm"
    } else if output.starts_with("impact_speed") {
        "m/s"
    } else if output.starts_with("normal_force") {
        "N"
    } else {
        "mm/s"
    };
    crate::study::plot::lines_with_ranges(
        path,
        &format!("{output} against {x_key} ({})", plan.base.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default()),
        x_key,
        &format!("{output} [{unit}]"),
        &groups.into_iter().map(|(label, points)| crate::study::plot::Series { label, points }).collect::<Vec<_>>(),
        &ranges,
    )
}
