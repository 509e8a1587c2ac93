# Table of contents. Files under book/notebooks/ are the executed notebooks that
# `timid reproduce` writes there (sources in notebooks/).
format: jb-book
root: book/intro
parts:
  - caption: Getting started
    chapters:
      - file: book/notebooks/00_walkthrough
  - caption: Pipeline
    chapters:
      - file: book/notebooks/01_dataset
      - file: book/notebooks/02_features
      - file: book/chapters/03_train
        sections:
          - file: book/notebooks/03_train_mutex
          - file: book/notebooks/03_train_ordering
  - caption: Experiments
    chapters:
      - file: book/chapters/04_sim2real
      - file: book/chapters/05_ablations
      - file: book/chapters/06_baselines
      - file: book/chapters/07_qualitative
