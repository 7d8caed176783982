//! The viewer layout for review, sent with every recording and available as an `.rbl` file.
//!
//! Layout (left to right): the 3-D cell above the sensor plots (tabs: wrist force, wrist torque,
//! grip force, arm joints and gripper opening, planner statistics); the c-space 3-D view above the
//! start and goal sector slices; the rule-firing log above the symbolic state. The viewer's own
//! panels (blueprint tree, selection, the time panel's stream tree) start collapsed: the views
//! fill the viewer, and their size does not depend on panel sizes the viewer remembers from an
//! earlier visit (it keeps them in the browser's storage), so a recording opened at the same time
//! is drawn the same each time.

use rerun::blueprint::components::{PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, BlueprintActivation, BlueprintPanel, Horizontal, SelectionPanel, Spatial2DView,
    Spatial3DView, Tabs, TextDocumentView, TextLogView, TimePanel, TimeSeriesView, Vertical,
};

use crate::VizError;

/// The review layout. Built anew for each recording (a `Blueprint` is consumed when sent).
/// `paused`: time stands still where the viewer opens it (a file under review, opened at an
/// operation); else the viewer plays or follows the live data.
pub(crate) fn review_blueprint(paused: bool) -> Blueprint {
    let cell = Spatial3DView::new("cell").with_origin("/world");
    let plots = Tabs::new([
        TimeSeriesView::new("wrist force [N]")
            .with_origin("/sensors/force_n")
            .into(),
        TimeSeriesView::new("wrist torque [N·m]")
            .with_origin("/sensors/torque_nm")
            .into(),
        TimeSeriesView::new("grip force [N]")
            .with_origin("/sensors/grip_force_n")
            .into(),
        TimeSeriesView::new("arm: joints [rad], gripper [m]")
            .with_origin("/robot")
            .into(),
        TimeSeriesView::new("planner: expanded cells, ms")
            .with_origin("/planner")
            .into(),
    ]);
    let cspace = Spatial3DView::new("c-space (r, φ, z)").with_origin("/cspace");
    let slices = Horizontal::new([
        Spatial2DView::new("start sector")
            .with_origin("/cspace_slices/start")
            .into(),
        Spatial2DView::new("goal sector")
            .with_origin("/cspace_slices/goal")
            .into(),
    ]);
    let log = TextLogView::new("rules and actions").with_origin("/log");
    let state = TextDocumentView::new("symbolic state").with_origin("/state");
    Blueprint::new(
        Horizontal::new([
            Vertical::new([cell.into(), plots.into()])
                .with_row_shares([3.0, 2.0])
                .into(),
            Vertical::new([cspace.into(), slices.into()])
                .with_row_shares([3.0, 2.0])
                .into(),
            Vertical::new([log.into(), state.into()])
                .with_row_shares([3.0, 2.0])
                .into(),
        ])
        .with_column_shares([4.0, 3.0, 2.0]),
    )
    .with_auto_layout(false)
    .with_auto_views(false)
    .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
    .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
    .with_time_panel({
        // Collapsed: the play controls and the time line, without the stream tree.
        let panel = TimePanel::new()
            .with_timeline("sim_time")
            .with_state(PanelState::Collapsed);
        if paused {
            panel.with_play_state(PlayState::Paused)
        } else {
            panel
        }
    })
}

/// The review layout as an `.rbl` file (a blueprint-only Rerun stream) for application
/// `application_id`, e.g. for a viewer opened on a recording that lacks it:
/// `index.html?url=<recording>&url=<this file>` (the 0.36 web viewer takes `url` repeatedly).
///
/// Every recording this crate writes already carries the same blueprint (active and the
/// application's default); in files, time stands still (paused) where the viewer opens it.
pub fn review_blueprint_rbl(application_id: &str) -> Result<Vec<u8>, VizError> {
    let (rec, storage) = rerun::RecordingStreamBuilder::new(rerun::ApplicationId::new_or_unknown(
        application_id.to_owned(),
    ))
    .blueprint()
    .send_properties(false)
    .memory()?;
    review_blueprint(true).send(
        &rec,
        BlueprintActivation {
            make_active: true,
            make_default: true,
        },
    )?;
    rec.flush_blocking()
        .map_err(|e| VizError::Flush(e.to_string()))?;
    // The memory stream announces an (empty) store of its own; keep only the layout's store.
    let own = rec.store_info().map(|info| info.store_id.clone());
    let msgs = storage
        .take()
        .into_iter()
        .filter(|m| Some(m.store_id()) != own.as_ref());
    rerun::external::re_log_encoding::Encoder::encode(msgs.map(Ok))
        .map_err(|e| VizError::Flush(e.to_string()))
}
