"""Tables as a reader sees them: row labels as plain columns, names in words, no row numbers.

:func:`readable` is what every chapter shows a table through. Metrics that are fractions are
shown in percent with one decimal, as the paper's tables print them; names of the code
(``roc_auc``, ``video_roc_auc``) become the names of the field.
"""

from __future__ import annotations

import numbers

import pandas as pd
from pandas.io.formats.style import Styler

#: Column names of the code and the words a reader knows them by.
COLUMN_NAMES = {
    "AP": "AP", "AR": "AR", "F1": "F1",
    "pr_auc": "PR-AUC", "roc_auc": "ROC-AUC", "ROC_AUC": "ROC-AUC",
    "video_roc_auc": "video ROC-AUC", "val_video_auc": "val. video ROC-AUC",
    "val_sufficiency": "val. sufficiency", "test_f1": "test F1",
    "test_f1_mean": "test F1 mean", "test_f1_std": "test F1 std",
    "inference_seconds": "inference (s)", "train_seconds": "training (s)",
    "mean_frames": "frames (mean)", "mistake_share_of_mistakes": "mistake frames of a mistake video",
}


def column_name(name, percent: bool = False) -> str:
    """The words for a column of the code, `` (%)`` added to a metric shown in percent."""
    if isinstance(name, tuple):  # a MultiIndex column: its levels joined
        words = " ".join(column_name(part) for part in name if str(part))
    else:
        words = COLUMN_NAMES.get(name, str(name).replace("_", " "))
    return f"{words} (%)" if percent and "%" not in words else words


def shown_number(value, digits: int = 1) -> str:
    """A cell's text: a real number to ``digits`` decimals, one too small for them (a learning
    rate of 5e-05) to two significant digits instead of as zero; anything else as it is."""
    if not isinstance(value, numbers.Real) or isinstance(value, numbers.Integral):
        return str(value)
    if value != 0 and abs(value) < 10 ** -digits:
        return f"{value:.2g}"
    return f"{value:.{digits}f}"


def readable(table: pd.DataFrame, percent: tuple[str, ...] = (), digits: int = 1) -> Styler:
    """``table`` for a page: its named index levels as the first columns, the columns in
    ``percent`` (fractions) times 100, numbers to ``digits`` decimals (:func:`shown_number`), no
    row numbers."""
    frame = table.copy()
    if any(name is not None for name in frame.index.names):
        frame = frame.reset_index()
    elif not isinstance(frame.index, pd.RangeIndex):
        raise ValueError("name the index levels of a table with row labels (rename_axis) "
                         "so that they get a heading")
    missing = [name for name in percent if name not in frame.columns]
    if missing:
        raise KeyError(f"no column {', '.join(map(str, missing))} to show in percent")
    for name in percent:
        frame[name] = 100 * frame[name]
    frame.columns = [column_name(name, name in percent) for name in frame.columns]
    return (frame.style.hide(axis="index")
            .format(lambda value: shown_number(value, digits), na_rep="")
            .set_table_attributes('class="dataframe"'))
