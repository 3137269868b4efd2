"""The Foxglove layout of the live view (``docs/foxglove/swarm_infiltration_layout.json``), built with the
Foxglove SDK's layout types: the 3D scene of /scene seen from above (with /attacker/plan and the simulator's
markers off, the scene draws them), the episode status, the diagnostics of every node, and the HAS ellipse's
semi-axes and the attacker's speed over time.

``python -m swarm_infiltration.view.foxglove_layout FILE`` writes it; Foxglove imports it from its Layouts menu.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import foxglove.layouts as fl

from swarm_infiltration.view.live import SCENE_TOPIC


def layout() -> fl.Layout:
    scene = fl.ThreeDeePanel(
        title="swarm",
        config=fl.ThreeDeeConfig(
            follow_tf="world",
            camera_state=fl.ThreeDeeCameraState(
                perspective=False, distance=1600.0, phi=180.0, theta_offset=0.0, target=(550.0, 500.0, 0.0)
            ),
            topics={
                SCENE_TOPIC: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                "/visualization/markers": fl.BaseRendererRosMarkerTopicSettings(visible=False),
            },
        ),
    )
    plot = fl.PlotPanel(
        title="HAS ellipse and attacker speed",
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(value="/swarm_model/ellipses.observed_a", label="ellipse a (px)"),
                fl.PlotSeries(value="/swarm_model/ellipses.observed_b", label="ellipse b (px)"),
                fl.PlotSeries(value="/swarm/state.attacker_vx", label="attacker vx (px/tick)"),
                fl.PlotSeries(value="/swarm/state.attacker_vy", label="attacker vy (px/tick)"),
            ],
            show_legend=True,
        ),
    )
    side = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(
                content=fl.RawMessagesPanel(title="episode", config=fl.RawMessagesConfig(topic_path="/episode/status"))
            ),
            fl.SplitItem(content=fl.DiagnosticsSummaryPanel(config=fl.DiagnosticsSummaryConfig())),
            fl.SplitItem(content=plot),
        ],
    )
    return fl.Layout(
        content=fl.SplitContainer(
            direction="row", items=[fl.SplitItem(proportion=2, content=scene), fl.SplitItem(content=side)]
        )
    )


def layout_json() -> str:
    """The layout as the indented JSON committed in docs/foxglove."""
    return json.dumps(json.loads(layout().to_json()), indent=2) + "\n"


def main(argv: list[str] | None = None) -> int:
    cmd = argparse.ArgumentParser(
        prog="python -m swarm_infiltration.view.foxglove_layout", description=__doc__.splitlines()[0]
    )
    cmd.add_argument("file", type=Path, help="JSON file to write")
    cmd.parse_args(argv).file.write_text(layout_json())
    return 0


if __name__ == "__main__":
    sys.exit(main())
