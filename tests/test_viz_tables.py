"""Tables for a page: row labels become columns, code names become words, AUCs go to percent."""

import re

import pandas as pd
import pytest

from timid.viz.tables import column_name, readable, shown_number


def cells(html: str, tag: str) -> list[str]:
    return [text.strip() for text in re.findall(rf"<{tag}[^>]*>([^<]*)</{tag}>", html)]


def test_row_labels_become_columns_and_fractions_percent_without_row_numbers():
    table = pd.DataFrame({"roc_auc": [0.9312, 0.5], "seeds": [3, 1]},
                         index=pd.MultiIndex.from_tuples([("mutex", "timid"), ("ordering", "lstm_ae")],
                                                         names=["task", "model"]))
    html = readable(table, percent=("roc_auc",)).to_html()
    assert cells(html, "th") == ["task", "model", "ROC-AUC (%)", "seeds"]
    assert cells(html, "td") == ["mutex", "timid", "93.1", "3", "ordering", "lstm_ae", "50.0", "1"]
    assert "row_heading" not in html  # no index column


def test_an_unnamed_index_of_labels_is_refused_and_a_missing_percent_column_named():
    with pytest.raises(ValueError, match="name the index levels"):
        readable(pd.DataFrame({"x": [1]}, index=["ground truth"]))
    with pytest.raises(KeyError, match="no column pr_auc"):
        readable(pd.DataFrame({"x": [1.0]}), percent=("pr_auc",))


def test_column_names_in_words():
    assert column_name("video_roc_auc", percent=True) == "video ROC-AUC (%)"
    assert column_name("F1 (%)", percent=True) == "F1 (%)"
    assert column_name("max_seq_len") == "max seq len"
    assert column_name(("F1", "paper")) == "F1 paper"
    assert column_name(("perfect perception", "roc_auc"), percent=True) == "perfect perception ROC-AUC (%)"


def test_a_number_too_small_for_the_decimals_is_shown_not_rounded_to_zero():
    table = pd.DataFrame({"lr": [5e-5, 2e-4, 1e-3, 0.0], "F1": [0.5, 12.34, 0.04, 1.0], "seeds": [5, 5, 5, 1]})
    assert cells(readable(table).to_html(), "td") == [
        "5e-05", "0.5", "5", "0.0002", "12.3", "5", "0.001", "0.04", "5", "0.0", "1.0", "1"]
    assert shown_number(float("inf")) == "inf" and shown_number("full") == "full"
