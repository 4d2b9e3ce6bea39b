"""The Foxglove layout shipped with flie-bt (``flie_bt/report/foxglove_layout.json``), built with the SDK.

Why built, not hand-written: ``foxglove.layouts`` types every panel's settings, so a topic or field
renamed in :mod:`flie_bt.report.mcap_sink` breaks here, not silently in the app. The JSON file is what a
user imports (Foxglove: Layouts > Import from file); ``python -m flie_bt.report.foxglove_layout``
rewrites it and the tests check that the shipped file is what this module builds.

The layout: a 3-D panel (world frame, following the vehicle) with the structures, the merged cloud,
each frame's P_c kept for the whole run, the flown path, the view poses, the POI and the next view
pose; the RGB and depth images; plots of γ against the threshold and of the standoff against d_safety;
the tree's log; and a tab with the tree's nodes (raw messages).
"""

from __future__ import annotations

from pathlib import Path

import foxglove.layouts as fl

LAYOUT_FILE = Path(__file__).with_name("foxglove_layout.json")
RUN_DECAY_S = 1e6  # keep every frame's P_c on screen for the whole run (Foxglove's decay time, s)


def _points(color: str, size: float, decay: float | None = None) -> fl.BaseRendererPointCloudTopicSettings:
    return fl.BaseRendererPointCloudTopicSettings(
        visible=True, point_size=size, color_mode="flat", flat_color=color, decay_time=decay
    )


def flie_layout() -> fl.Layout:
    """The layout for a run.mcap or a live mission (the topics of docs/recording.md)."""
    scene = fl.BaseRendererSceneUpdateTopicSettings(visible=True)
    three_d = fl.ThreeDeePanel(
        title="Mission (world)",
        config=fl.ThreeDeeConfig(
            follow_tf="base",
            fixed_frame="world",
            topics={
                "/flie/structures": scene,
                "/flie/cloud": _points("#4fc3f7", 3.0, RUN_DECAY_S),
                "/flie/cloud/merged": _points("#ffffff", 2.0),
                "/flie/path": scene,
                "/flie/view_poses": scene,
                "/flie/targets": scene,
            },
        ),
    )
    rgb = fl.ImagePanel(
        title="RGB", config=fl.ImageConfig(image_mode=fl.ImageModeConfig(image_topic="/flie/camera/rgb"))
    )
    depth = fl.ImagePanel(
        title="Depth (m)",
        config=fl.ImageConfig(
            image_mode=fl.ImageModeConfig(
                image_topic="/flie/camera/depth", color_mode="colormap", color_map="turbo",
                min_value=0.0, max_value=6000.0,
            )
        ),
    )  # fmt: skip
    similarity = fl.PlotPanel(
        title="Scene recognition: γ and threshold",
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(value="/flie/scene.similarity", label="γ similarity", show_line=False),
                fl.PlotSeries(value="/flie/scene.threshold", label="threshold", line_interpolation="step"),
            ],
            show_legend=True,
        ),
    )
    standoff = fl.PlotPanel(
        title="Standoff (m)",
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(value="/flie/standoff.distance", label="distance to POI"),
                fl.PlotSeries(value="/flie/standoff.desired", label="d_safety", line_style="dashed"),
            ],
            show_legend=True,
        ),
    )
    log = fl.LogPanel(
        title="Tree and run log", config=fl.LogConfig(topic_to_render="/flie/log", show_name=True)
    )
    tree = fl.RawMessagesPanel(title="Tree nodes", config=fl.RawMessagesConfig(topic_path="/flie/tree.nodes"))
    images = fl.SplitContainer(
        direction="column", items=[fl.SplitItem(content=rgb), fl.SplitItem(content=depth)]
    )
    plots = fl.SplitContainer(
        direction="column", items=[fl.SplitItem(content=similarity), fl.SplitItem(content=standoff)]
    )
    bottom = fl.TabContainer(
        tabs=[fl.TabItem(title="Log", content=log), fl.TabItem(title="Tree", content=tree)]
    )
    left = fl.SplitContainer(
        direction="column",
        items=[fl.SplitItem(proportion=2, content=three_d), fl.SplitItem(proportion=1, content=bottom)],
    )
    right = fl.SplitContainer(
        direction="column", items=[fl.SplitItem(proportion=1, content=images), fl.SplitItem(content=plots)]
    )
    return fl.Layout(
        content=fl.SplitContainer(
            direction="row",
            items=[fl.SplitItem(proportion=3, content=left), fl.SplitItem(proportion=2, content=right)],
        )
    )


def layout_json() -> str:
    """The layout as the JSON text shipped in :data:`LAYOUT_FILE` (indented, newline-terminated)."""
    import json

    return json.dumps(json.loads(flie_layout().to_json()), indent=2, ensure_ascii=False) + "\n"


if __name__ == "__main__":  # pragma: no cover - regenerates the shipped file
    LAYOUT_FILE.write_text(layout_json(), encoding="utf-8")
    print(f"wrote {LAYOUT_FILE}")
