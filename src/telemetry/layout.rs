//! The viewer layout sent with every recording.

use rerun::RecordingStream;

/// The viewer layout for runs under `roots` (each `""` or ending with `/`, as
/// [`TelemetrySink::root`](crate::telemetry::stream::TelemetrySink::root)): on the left one tab per run with its bodies and verdict prefixes in
/// 3D above its verdict and outcome log (ADV runs' tabs first); on the right the time series of
/// every run overlaid (sampler, each prefix's `f` by verdict, episode return, failures, CoachNet
/// loss), so VMC and ADV share axes.
///
/// Rerun's entity-path queries only take a trailing `/**` wildcard, so the queries are spelled out
/// per run.
pub fn layout(roots: &[String]) -> rerun::blueprint::Blueprint {
    use rerun::blueprint::{
        BarChartView, Blueprint, BlueprintPanel, ContainerLike, Horizontal, SelectionPanel,
        Spatial3DView, Tabs, TextLogView, TimePanel, TimeSeriesView, Vertical,
        components::PanelState,
    };
    let name = |root: &str| {
        let trimmed = root.trim_end_matches('/');
        if trimmed.is_empty() {
            "run".to_string()
        } else {
            trimmed.to_string()
        }
    };
    // ADV runs first: they are the ones with rejected episodes to look at.
    let mut ordered: Vec<&String> = roots.iter().collect();
    ordered.sort_by_key(|root| !root.ends_with("adv/"));
    let tabs: Vec<ContainerLike> = ordered
        .into_iter()
        .map(|root| {
            let world = Spatial3DView::new(format!("{}: bodies and verdicts", name(root)))
                .with_origin("/")
                .with_contents([
                    format!("+ /{root}world/**"),
                    format!("+ /{root}verdicts/accepted/**"),
                    format!("+ /{root}verdicts/rejected/**"),
                ]);
            let log = TextLogView::new(format!("{}: verdicts and outcomes", name(root)))
                .with_contents([
                    format!("+ /{root}verdicts/log"),
                    format!("+ /{root}episodes/log"),
                    format!("+ /{root}replay/**"),
                ]);
            let mut rows: Vec<ContainerLike> = vec![world.into(), log.into()];
            let mut shares = vec![3.0, 1.0];
            if root.ends_with("stage1/") {
                // Where CoachNet's Table 1 is logged: its calibration after stage 1.
                let calibration = Horizontal::new(["wsp", "mlp"].map(|model| {
                    BarChartView::new(format!(
                        "{}: {model} calibration (observed failure rate per tenth of p(fail))",
                        name(root)
                    ))
                    .with_contents([format!("+ /{root}coach/{model}/calibration")])
                    .into()
                }));
                rows.push(calibration.into());
                shares.push(1.0);
            }
            Vertical::new(rows)
                .with_name(name(root))
                .with_row_shares(shares)
                .into()
        })
        .collect();
    let series = |title: &str, suffixes: &[&str]| -> ContainerLike {
        TimeSeriesView::new(title)
            .with_contents(
                roots
                    .iter()
                    .flat_map(|root| suffixes.iter().map(move |s| format!("+ /{root}{s}")))
                    .collect::<Vec<_>>(),
            )
            .into()
    };
    let charts = Vertical::new([
        series(
            "sampler: acceptance rate, mu, mean f",
            &["sampler/acceptance_rate", "sampler/mu", "sampler/mean_f"],
        ),
        series(
            "f of every scored prefix: accepted, rejected",
            &["sampler/f_accepted", "sampler/f_rejected"],
        ),
        series("episode return", &["charts/episode_return"]),
        series("failures per update", &["charts/failures"]),
        series(
            "CoachNet loss",
            &["losses/coach", "losses/coach_bce", "losses/coach_mse"],
        ),
    ]);
    Blueprint::new(
        Horizontal::new([Tabs::new(tabs).into(), charts.into()]).with_column_shares([0.6, 0.4]),
    )
    // The tree and selection panels stay one click away; the views get the room.
    .with_blueprint_panel(BlueprintPanel::from_state(PanelState::Collapsed))
    .with_selection_panel(SelectionPanel::from_state(PanelState::Collapsed))
    .with_time_panel(TimePanel::new().with_timeline("env_step"))
}

/// Sends [`layout`] for `roots` as the recording's active and default blueprint.
pub fn send_layout(rec: &RecordingStream, roots: &[String]) {
    let activation = rerun::blueprint::BlueprintActivation {
        make_active: true,
        make_default: true,
    };
    if let Err(e) = layout(roots).send(rec, activation) {
        eprintln!("warning: cannot send the Rerun layout ({e}); the viewer will lay it out itself");
    }
}
