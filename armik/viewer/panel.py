"""The side panel (imgui): model menu, FK/IK mode, one slider per q entry within its limits
(degrees for revolute and ball components, metres for prismatic), IK damping and time budget, pins.

:func:`draw_panel` edits the session directly for continuous values (sliders) and returns the
discrete :class:`~armik.viewer.input.Action` s the user clicked (model switch, mode, clear pins),
so the app handles them exactly like key presses.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from armik.control.session import BUDGET_RANGE
from armik.core.spec import JointKind
from armik.viewer.input import MODEL_ACTIONS, Action

PANEL_WIDTH = 300
#: What the panel takes from the window's right edge, margins included [px].
PANEL_ROOM = PANEL_WIDTH + 16
#: The panel's imgui window (extensions append sections to it).
PANEL_WINDOW = "armik"
SELECTED = (1.0, 0.75, 0.3, 1.0)
DIM = (0.62, 0.65, 0.70, 1.0)


def _fmt(x: float) -> str:
    return f"{x:.0f}" if abs(x) >= 10 else f"{x:.3g}"


def slider_format(kind: JointKind, lower: float, upper: float) -> tuple[str, float, float, float]:
    """(imgui value format, scale from q units to shown units, shown lower, shown upper)."""
    if kind is JointKind.PRISMATIC:
        return ("%.3f m", 1.0, lower, upper)
    return ("%.1f\u00b0", math.degrees(1.0), math.degrees(lower), math.degrees(upper))


def limits_text(kind: JointKind, lower: float, upper: float) -> str:
    """The joint limits as the panel prints them next to the slider."""
    if kind is JointKind.PRISMATIC:  # [m], as the slider says
        return f"[{_fmt(lower)}, {_fmt(upper)}]"
    lo, hi = math.degrees(lower), math.degrees(upper)
    if abs(lo + hi) < 0.05:
        return f"\u00b1{hi:.0f}\u00b0"
    return f"[{lo:.0f}, {hi:.0f}]\u00b0"


def draw_panel(
    ui: Any,
    session: Any,
    size: tuple[int, int],
    model_names: Sequence[str],
    status: Sequence[str] = (),
) -> list[Action]:
    """Draw the panel at the window's right edge, with the extensions' ``status`` lines (e.g.
    servo health) in a last section. Returns the Actions the user clicked."""
    from imgui_bundle import imgui

    actions: list[Action] = []
    w, h = size
    imgui.set_next_window_pos(imgui.ImVec2(w - PANEL_WIDTH - 8, 8), imgui.Cond_.always)
    imgui.set_next_window_size(imgui.ImVec2(PANEL_WIDTH, h - 16), imgui.Cond_.always)
    imgui.set_next_window_bg_alpha(0.82)
    flags = imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_resize
    expanded, _ = imgui.begin(PANEL_WINDOW, None, flags)
    ui.remember_window()
    if not expanded:
        imgui.end()
        return actions
    # model menu and mode
    imgui.set_next_item_width(PANEL_WIDTH - 70)
    labels = [f"{i + 1}  {n}" for i, n in enumerate(model_names)]
    changed, idx = imgui.combo("model", session.model_index, labels)
    if changed and idx != session.model_index and idx < len(MODEL_ACTIONS):
        actions.append(MODEL_ACTIONS[idx])
    if imgui.radio_button("FK", session.mode.value == "fk") and session.mode.value != "fk":
        actions.append(Action.TOGGLE_MODE)
    imgui.same_line()
    if imgui.radio_button("IK", session.mode.value == "ik") and session.mode.value != "ik":
        actions.append(Action.TOGGLE_MODE)
    imgui.same_line()
    if imgui.button("Rest (R)"):
        actions.append(Action.REST_POSE)
    imgui.same_line()
    if imgui.button("Help (H)"):
        actions.append(Action.HELP)

    imgui.separator_text(f"joints ({session.model.dof} dof)")
    # the joint list scrolls on its own; header and IK settings stay in view
    n_pins = len(session.pins)
    reserve = 84 + (21 * n_pins + 27 if n_pins else 22) + (19 * len(status) + 30 if status else 0)
    rows = 25.0 * len(session.entries) + 6.0
    height = min(rows, max(90.0, imgui.get_content_region_avail().y - reserve))
    imgui.begin_child("joint list", imgui.ImVec2(0, height))
    _joint_sliders(ui, session)
    imgui.end_child()

    imgui.separator_text("inverse kinematics")
    imgui.set_next_item_width(PANEL_WIDTH - 110)
    changed, d = imgui.slider_float(
        "damping", session.damping, 1e-7, 1.0, "%.2g", imgui.SliderFlags_.logarithmic
    )
    if changed:
        session.damping = float(d)
    imgui.set_next_item_width(PANEL_WIDTH - 110)
    lo, hi = BUDGET_RANGE
    changed, b = imgui.slider_float(
        "ms/frame", 1e3 * session.budget_s, 1e3 * lo, 1e3 * hi, "%.2g",
        imgui.SliderFlags_.logarithmic,
    )
    if changed:
        session.budget_s = min(hi, max(lo, float(b) / 1e3))
    errors = session.pin_errors()
    for i, pin in enumerate(session.pins):
        col = SELECTED if i == session.selected_pin else DIM
        imgui.text_colored(imgui.ImVec4(*col), f"pin {i + 1}  {pin.link}  {errors[i]:.4f} m")
        imgui.same_line(PANEL_WIDTH - 40)
        if imgui.small_button(f"x##pin{i}"):
            session.remove_pin(i)
    if session.pins and imgui.button("Clear pins (C)"):
        actions.append(Action.CLEAR_PINS)
    if not session.pins:
        imgui.text_colored(imgui.ImVec4(*DIM), "IK: drag a link; Shift keeps the pin")
    if status:
        imgui.separator_text("status")
        for line in status:
            imgui.text(line.strip())
    imgui.end()
    return actions


#: Narrowest joint slider [px]; a joint name wider than the rest of the row is shortened.
MIN_SLIDER_W = 90.0
CELL_PAD = 8.0  # imgui's cell padding and spacing per column [px]


def fit_label(label: str, width: float, measure: Any) -> str:
    """``label`` if ``measure(label)`` [px] fits ``width``, else shortened in the middle with
    "~", keeping the start and the end: a ball joint's axis (".x") always shows."""
    if measure(label) <= width:
        return label
    head, dot, axis = label.rpartition(".")
    tail = dot + axis if head and len(axis) <= 2 else label[-2:]
    base = head if dot and len(axis) <= 2 else label[:-2]
    for n in range(len(base) - 1, 0, -1):
        cand = base[:n] + "~" + tail
        if measure(cand) <= width:
            return cand
    return "~" + tail


def joint_columns(
    labels: Sequence[str], limits: Sequence[str], avail: float, measure: Any
) -> tuple[float, float, float]:
    """Widths [px] of the joint table's (slider, name, limits) columns in ``avail`` px: the
    name column as wide as the widest name (no name cut), the limits as wide as the widest
    limits text, the slider the rest but at least :data:`MIN_SLIDER_W` (then names are
    shortened by :func:`fit_label`, the full name in the tooltip)."""
    name_w = max((measure(t) for t in labels), default=0.0)
    lim_w = max((measure(t) for t in limits), default=0.0)
    room = avail - 3 * CELL_PAD
    name_w = max(0.0, min(name_w, room - lim_w - MIN_SLIDER_W))
    return (max(MIN_SLIDER_W, room - name_w - lim_w), name_w, lim_w)


def _joint_sliders(ui: Any, session: Any) -> None:
    """One table row per q entry; only the rows in view are submitted (a list clipper), and
    the selected one is always (so it can be scrolled into view)."""
    from imgui_bundle import imgui

    flags = imgui.TableFlags_.sizing_fixed_fit | imgui.TableFlags_.no_pad_outer_x
    if not imgui.begin_table("joints", 3, flags):
        return
    entries = session.entries
    widths = joint_columns(
        [e.label for e in entries], [limits_text(e.value_kind, e.lower, e.upper) for e in entries],
        imgui.get_content_region_avail().x, lambda t: imgui.calc_text_size(t).x,
    )
    ui.joint_name_width = widths[1]
    ui.joint_name_need = max((imgui.calc_text_size(e.label).x for e in entries), default=0.0)
    imgui.table_setup_column("value", imgui.TableColumnFlags_.width_fixed, widths[0])
    imgui.table_setup_column("joint", imgui.TableColumnFlags_.width_fixed, widths[1])
    imgui.table_setup_column("limits", imgui.TableColumnFlags_.width_fixed, widths[2])
    clipper = imgui.ListClipper()
    clipper.begin(len(session.entries))
    if session.entries:
        clipper.include_item_by_index(session.selected)
    while clipper.step():
        for pos in range(clipper.display_start, clipper.display_end):
            _joint_row(ui, session, pos)
    clipper.end()
    imgui.end_table()


def _joint_row(ui: Any, session: Any, pos: int) -> None:
    from imgui_bundle import imgui

    e = session.entries[pos]
    fmt, scale, lo, hi = slider_format(e.value_kind, e.lower, e.upper)
    selected = pos == session.selected
    imgui.table_next_row()
    imgui.table_set_column_index(0)
    imgui.set_next_item_width(-1)
    value = float(session.q[e.index]) * scale
    changed, v = imgui.slider_float(f"##q{pos}", value, lo, hi, fmt)
    r0, r1 = imgui.get_item_rect_min(), imgui.get_item_rect_max()
    ui.item_rects[f"q{pos}"] = (r0.x, r0.y, r1.x - r0.x, r1.y - r0.y)
    active, deactivated = imgui.is_item_activated(), imgui.is_item_deactivated()
    hovered = imgui.is_item_hovered()
    imgui.table_set_column_index(1)
    if selected and ui.scrolled_to != (session.model_index, pos):
        imgui.set_scroll_here_y(0.5)  # keep the joint chosen by key or click in view
        ui.scrolled_to = (session.model_index, pos)
    shown = fit_label(e.label, ui.joint_name_width, lambda t: imgui.calc_text_size(t).x)
    ui.joint_labels[pos] = shown
    if selected:
        imgui.text_colored(imgui.ImVec4(*SELECTED), shown)
    else:
        imgui.text(shown)
    if imgui.is_item_hovered():  # the full name (a very long one is shortened in the row)
        imgui.set_tooltip(f"{e.label}: {limits_text(e.value_kind, e.lower, e.upper)}")
    imgui.table_set_column_index(2)
    imgui.text_colored(imgui.ImVec4(*DIM), limits_text(e.value_kind, e.lower, e.upper))
    if active:
        session.selected = pos
        # the row is under the cursor already: scrolling it to the middle would move the
        # slider away from the pointer that is dragging it
        ui.scrolled_to = (session.model_index, pos)
    if changed:
        session.set_entry(pos, v / scale, key=("slider", pos))
    if deactivated:
        session.end_edit()
    if hovered and not e.limited:
        imgui.set_tooltip("no joint limit: the slider spans one turn / 1 m")


def draw_help(
    ui: Any,
    size: tuple[int, int],
    rows: Sequence[tuple[str, str]],
    recent: Sequence[str] = (),
) -> None:
    """The help overlay: every key and mouse binding, in two columns of (keys, what), then the
    ``recent`` messages (newest first) in full."""
    from imgui_bundle import imgui

    w, h = size
    width = min(w - 40, 900)
    imgui.set_next_window_pos(
        imgui.ImVec2(w / 2, h / 2), imgui.Cond_.always, imgui.ImVec2(0.5, 0.5)
    )
    imgui.set_next_window_size(imgui.ImVec2(width, h - 40), imgui.Cond_.always)
    imgui.set_next_window_bg_alpha(0.93)
    flags = (
        imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_resize | imgui.WindowFlags_.no_collapse
    )
    imgui.begin("Keys and mouse  (H / F1 closes)", None, flags)
    ui.remember_window()
    half = (len(rows) + 1) // 2
    table_flags = imgui.TableFlags_.row_bg | imgui.TableFlags_.sizing_stretch_prop
    if imgui.begin_table("help", 4, table_flags):
        imgui.table_setup_column("key", imgui.TableColumnFlags_.width_fixed, 150)
        imgui.table_setup_column("what", imgui.TableColumnFlags_.width_stretch)
        imgui.table_setup_column("key2", imgui.TableColumnFlags_.width_fixed, 150)
        imgui.table_setup_column("what2", imgui.TableColumnFlags_.width_stretch)
        for i in range(half):
            imgui.table_next_row()
            for col, j in ((0, i), (2, i + half)):
                if j < len(rows):
                    imgui.table_set_column_index(col)
                    imgui.text_colored(imgui.ImVec4(*SELECTED), rows[j][0])
                    imgui.table_set_column_index(col + 1)
                    imgui.text_wrapped(rows[j][1])
        imgui.end_table()
    if recent:
        imgui.separator_text("recent messages (newest first)")
        for text in recent:
            imgui.text_wrapped(text)
    imgui.end()


def draw_text_box(
    ui: Any,
    name: str,
    lines: Sequence[str | tuple[str, float]],
    corner: str,
    size: tuple[int, int],
) -> None:
    """A click-through box of text lines at the ``corner`` ("top-left" or "bottom-left"); a
    line may be (text, opacity). Its rect goes to ``ui.item_rects[name]`` (for the layout)."""
    from imgui_bundle import imgui

    ui.item_rects.pop(name, None)
    if not lines:
        return
    _w, h = size
    if corner == "top-left":
        imgui.set_next_window_pos(imgui.ImVec2(8, 8), imgui.Cond_.always)
    else:
        imgui.set_next_window_pos(imgui.ImVec2(8, h - 8), imgui.Cond_.always, imgui.ImVec2(0, 1))
    imgui.set_next_window_bg_alpha(0.55)
    flags = (
        imgui.WindowFlags_.no_decoration
        | imgui.WindowFlags_.always_auto_resize
        | imgui.WindowFlags_.no_inputs
        | imgui.WindowFlags_.no_focus_on_appearing
        | imgui.WindowFlags_.no_nav
        | imgui.WindowFlags_.no_saved_settings
    )
    imgui.push_style_var(imgui.StyleVar_.window_padding, imgui.ImVec2(8, 6))
    imgui.push_style_var(imgui.StyleVar_.item_spacing, imgui.ImVec2(8, 2))
    imgui.begin(name, None, flags)
    for i, line in enumerate(lines):
        text, alpha = (line, 1.0) if isinstance(line, str) else line
        if i == 0 and corner == "top-left":
            imgui.text_colored(imgui.ImVec4(*SELECTED), text)
        else:
            imgui.text_colored(imgui.ImVec4(0.92, 0.93, 0.95, alpha), text)
    if imgui.internal.get_current_window().was_active:  # measured (sized) since last frame
        p, s = imgui.get_window_pos(), imgui.get_window_size()
        ui.item_rects[name] = (p.x, p.y, s.x, s.y)
    imgui.end()
    imgui.pop_style_var(2)
