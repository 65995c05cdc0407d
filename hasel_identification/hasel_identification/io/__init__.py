"""Readers and writers of recordings: rosbag2 bags, CSV and MATLAB .mat."""
from .bag import COMMAND_TOPIC, DISTURBANCE_TOPIC, MEASUREMENT_TOPIC, cut_text, read_bag, write_bag
from .columns import CHANNELS, parse_mapping
from .csv_file import read_csv, read_paired, write_csv
from .load import load
from .matfile import read_mat, write_mat
from .options import add_input_arguments, describe, load_records

__all__ = ["load", "read_bag", "write_bag", "read_csv", "read_paired", "write_csv", "read_mat",
           "write_mat", "MEASUREMENT_TOPIC", "COMMAND_TOPIC", "DISTURBANCE_TOPIC", "CHANNELS",
           "parse_mapping", "add_input_arguments", "load_records", "describe", "cut_text"]
