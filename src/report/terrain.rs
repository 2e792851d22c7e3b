//! A terrain study's outputs (`spheropod terrain`): heat maps of survival and of the
//! survivors' body mass fraction, body radius and leg radius against slope and gravity, one
//! panel per ground and force cap; the steepest slope with a survivor per environment; and
//! the cells as tables ([`crate::analysis::terrain`] computes them).
//!
//! Layout of the output directory:
//!
//! ```text
//! DIR/index.html          the page (figures embedded)
//! DIR/terrain.md          the same tables in Markdown
//! DIR/figures/*.png|svg   the heat maps
//! DIR/tables/*.csv        terrain_limits.csv and terrain_cells.csv (full precision)
//! ```

use crate::analysis::terrain::{climb_limits, terrain_cells, ClimbLimit, TerrainCell, World};
use crate::report::figures::{write_terrain_figure, FigureFile, TerrainQuantity};
use crate::report::html::tables_page;
use crate::report::tables::{Table, Value};
use crate::report::{mkdir, tables_markdown, write, ReportError};
use std::path::{Path, PathBuf};

/// What [`write_terrain`] wrote and found.
#[derive(Debug, Clone)]
pub struct TerrainOutcome {
    /// The page.
    pub index: PathBuf,
    /// Every cell.
    pub cells: Vec<TerrainCell>,
    /// The climb limit of every environment, force cap and ground.
    pub limits: Vec<ClimbLimit>,
}

fn text(s: impl Into<String>) -> Value {
    Value::Text(s.into())
}

/// A slope given, with at least one decimal and as many as it has.
fn opt(v: Option<f64>) -> Value {
    v.map_or(text("–"), |v| Value::Given(v, 1))
}

/// The tables: the climb limits (shown), and every cell in full precision (CSV only).
pub fn terrain_tables(cells: &[TerrainCell], limits: &[ClimbLimit]) -> Vec<Table> {
    let mut slopes: Vec<f64> = cells.iter().map(|c| c.slope_deg).collect();
    slopes.sort_by(f64::total_cmp);
    slopes.dedup();
    let swept = slopes.iter().map(|&s| format!("{}°", crate::number::short(s))).collect::<Vec<_>>().join(", ");
    vec![
        Table {
            file: "terrain_limits.csv".into(),
            title: "The steepest slope anything climbs".into(),
            note: format!(
                "Per environment, force cap and ground: the gentlest and the steepest of the slopes swept ({swept}) at which some trial \
                 survives, and the gentlest swept slope above those, where (as at every steeper one) none does; – where there is none. \
                 On flat ground SPEC's foot paths have no stride along the ground (A·sin(0) = 0), so nothing climbs there."
            ),
            headers: [
                "environment",
                "g (m/s²)",
                "a_max (N/kg)",
                "mu",
                "gentlest slope with a survivor (°)",
                "steepest slope with a survivor (°)",
                "none from (°)",
                "in words",
            ]
            .map(String::from)
            .to_vec(),
            rows: limits
                .iter()
                .map(|l| {
                    vec![
                        text(&l.environment),
                        Value::gravity(l.gravity),
                        Value::Num(l.force_cap, 0),
                        Value::Given(l.mu, 2),
                        opt(l.gentlest),
                        opt(l.steepest),
                        opt(l.none_from),
                        text(l.describe()),
                    ]
                })
                .collect(),
            shown: true,
        },
        Table {
            file: "terrain_cells.csv".into(),
            title: "Every cell of the terrain study".into(),
            note: "Per slope, ground, environment and force cap: trials, survivors and the survivors' mean morphology.".into(),
            headers: [
                "slope (°)",
                "mu",
                "environment",
                "g (m/s²)",
                "a_max (N/kg)",
                "trials",
                "survivors",
                "survival",
                "body mass fraction",
                "body radius (m)",
                "leg radius (m)",
            ]
            .map(String::from)
            .to_vec(),
            rows: cells
                .iter()
                .map(|c| {
                    vec![
                        Value::Given(c.slope_deg, 1),
                        Value::Given(c.mu, 2),
                        text(&c.environment),
                        Value::gravity(c.gravity),
                        Value::Num(c.force_cap, 0),
                        Value::Count(c.runs),
                        Value::Count(c.survivors),
                        Value::Frac(c.survival),
                        Value::Frac(c.body_mass_fraction),
                        Value::Num(c.body_radius, 3),
                        Value::Num(c.leg_radius, 3),
                    ]
                })
                .collect(),
            shown: false,
        },
    ]
}

/// The heat maps of a terrain study: `(stem, caption, quantity)`.
fn quantities() -> [(&'static str, &'static str, TerrainQuantity); 4] {
    [
        (
            "terrain_survival",
            "Survivors of the trials per slope (rows) and environment (columns), one panel per force cap and ground; the colour is the survival rate.",
            TerrainQuantity {
                title: "Survival against slope and gravity",
                value: |c| c.survival,
                show: |c| format!("{}/{}", c.survivors, c.runs),
                range: (0.0, 1.0),
                range_labels: ("0%", "100%"),
            },
        ),
        (
            "terrain_body_mass",
            "The survivors' mean body mass fraction m_b/M per slope and environment; grey with – where nothing survives.",
            TerrainQuantity {
                title: "Survivors' body mass fraction against slope and gravity",
                value: |c| c.body_mass_fraction,
                show: |c| format!("{:.0}%", 100.0 * c.body_mass_fraction),
                range: (0.0, 1.0),
                range_labels: ("0%", "100%"),
            },
        ),
        (
            "terrain_body_radius",
            "The survivors' mean body radius r_b per slope and environment (cm); grey with – where nothing survives.",
            TerrainQuantity {
                title: "Survivors' body radius against slope and gravity",
                value: |c| c.body_radius,
                show: |c| format!("{:.1}", 100.0 * c.body_radius),
                range: (0.10, 0.30),
                range_labels: ("10 cm", "30 cm"),
            },
        ),
        (
            "terrain_leg_radius",
            "The survivors' mean leg radius (over the four legs) per slope and environment (cm); grey with – where nothing survives.",
            TerrainQuantity {
                title: "Survivors' mean leg radius against slope and gravity",
                value: |c| c.leg_radius,
                show: |c| format!("{:.1}", 100.0 * c.leg_radius),
                range: (0.03, 0.21),
                range_labels: ("3 cm", "21 cm"),
            },
        ),
    ]
}

/// Analyse every world and write the page, the Markdown, the heat maps and the tables into
/// `out`. `provenance` names the stores.
pub fn write_terrain(worlds: &[World], provenance: &[(String, String)], out: &Path) -> Result<TerrainOutcome, ReportError> {
    let fig_dir = out.join("figures");
    let tab_dir = out.join("tables");
    for d in [out, &fig_dir, &tab_dir] {
        mkdir(d)?;
    }
    let cells = terrain_cells(worlds);
    let limits = climb_limits(&cells);
    let tables = terrain_tables(&cells, &limits);
    for t in &tables {
        t.write_csv(&tab_dir)?;
    }
    let mut figures = Vec::new();
    for (stem, caption, q) in quantities() {
        let (png, svg) = write_terrain_figure(&fig_dir, stem, &q, &cells)?;
        figures.push(FigureFile { stem: stem.into(), title: q.title.into(), caption: caption.into(), png, svg });
    }
    let title = "spheropod — a study over terrain";
    write(&out.join("terrain.md"), &tables_markdown("A study over terrain", provenance, &tables, &figures))?;
    let page = tables_page(
        title,
        "How survival and the survivors' morphology move with the slope and gravity together, and the steepest slope anything climbs.",
        provenance,
        &tables,
        &figures,
    )?;
    let index = out.join("index.html");
    write(&index, &page)?;
    Ok(TerrainOutcome { index, cells, limits })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::synthetic::{record, theta};
    use crate::sim::SurvivorCriteria;

    #[test]
    fn a_terrain_study_writes_its_maps_and_names_its_limits() {
        let dir = std::env::temp_dir().join(format!("spheropod-terrain-{}", std::process::id()));
        let worlds: Vec<World> = [0.0, 25.0]
            .iter()
            .map(|&slope| {
                let mut records = Vec::new();
                for (env, g) in [("Moon", 1.62), ("Earth", 9.81)] {
                    for s in 0..3u64 {
                        let mut r = record(env, g, 60.0, s, theta([0.1; 4], 0.2, [0.0; 3]));
                        if slope > 0.0 && env == "Earth" {
                            r.terms.d_x = 0.1;
                            r.survivor = false;
                        }
                        records.push(r);
                    }
                }
                World { slope_deg: slope, mu: 0.9, records, criteria: SurvivorCriteria::default() }
            })
            .collect();
        let provenance = vec![("slope 0°".to_string(), "a.sqlite".to_string())];
        let out = write_terrain(&worlds, &provenance, &dir).unwrap();
        for f in ["index.html", "terrain.md", "tables/terrain_limits.csv", "tables/terrain_cells.csv", "figures/terrain_survival.png"] {
            assert!(dir.join(f).is_file(), "{f}");
        }
        let earth = out.limits.iter().find(|l| l.environment == "Earth").unwrap();
        assert_eq!((earth.steepest, earth.none_from), (Some(0.0), Some(25.0)));
        let md = std::fs::read_to_string(dir.join("terrain.md")).unwrap();
        assert!(md.contains("survivors at 0°; none at 25° or steeper"), "{md}");
        assert_eq!(std::fs::read_to_string(dir.join("tables/terrain_cells.csv")).unwrap().lines().count(), 1 + 4);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn the_climb_limits_show_every_ground_and_slope_given_apart() {
        // Issue 35: mu to two decimals and slopes to one made the grounds 0.901 and 0.904 (and
        // the slopes 10.25 and 10.3) read as one.
        let worlds: Vec<World> = [(10.25, 0.901), (10.3, 0.901), (10.25, 0.904), (10.3, 0.904)]
            .iter()
            .map(|&(slope_deg, mu)| {
                let records = (0..2u64).map(|s| record("Moon", 1.62, 60.0, s, theta([0.1; 4], 0.2, [0.0; 3]))).collect();
                World { slope_deg, mu, records, criteria: SurvivorCriteria::default() }
            })
            .collect();
        let cells = terrain_cells(&worlds);
        let tables = terrain_tables(&cells, &climb_limits(&cells));
        let shown: Vec<Vec<String>> = tables[0].rows.iter().map(|r| r.iter().map(Value::display).collect()).collect();
        assert_eq!(shown.len(), 2, "{shown:?}");
        assert_eq!((shown[0][3].as_str(), shown[1][3].as_str()), ("0.901", "0.904"), "{shown:?}");
        assert_eq!((shown[0][4].as_str(), shown[0][5].as_str()), ("10.25", "10.3"), "{shown:?}");
        let cells_shown: Vec<String> = tables[1].rows.iter().map(|r| format!("{} {}", r[0].display(), r[1].display())).collect();
        assert_eq!(cells_shown, ["10.25 0.901", "10.3 0.901", "10.25 0.904", "10.3 0.904"]);
        // The values of before keep their look: at least one decimal for a slope, two for mu.
        assert_eq!((Value::Given(25.0, 1).display(), Value::Given(0.9, 2).display()), ("25.0".into(), "0.90".into()));
        assert_eq!(Value::Given(1e-300, 1).display(), "1e-300");
    }
}
