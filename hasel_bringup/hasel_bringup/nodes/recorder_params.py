"""The parameter table of hasel_recorder (docs/graph.md, "hasel_recorder")."""
from __future__ import annotations

from hasel_ros import names

PARAMETERS = {
    "topics": (list, "topics to record: '/name' (known graph topic) or '/name=pkg/msg/Type'; "
               "empty = every graph topic", None, True),
    "output_dir": ("out/bags", "folder in which the bag folder is created", None, True),
    "bag_name": ("", "bag folder name; empty = hasel_<YYYYmmdd_HHMMSS>", None, True),
    "queue_depth": (1000, "DDS history depth per subscription (keep-last)", (1, 100000), True),
    "report_period_s": (5.0, "log the message counts this often (wall), s; 0 = never",
                        (0.0, 3600.0), True),
    "require_publishers": (list, "recorded topics that must each have >= 1 matched publisher "
                           "before ready_topic says true (the lock-step sim waits for it); "
                           "empty = ready at once", None, True),
    "ready_topic": (names.RECORDER_READY, "std_msgs/Bool, transient local: false until every "
                    "require_publishers subscription is matched, then true", None, True),
    "take_period_s": (0.01, "real time: take every waiting message each this often (wall), s; "
                      "0 = a callback per message (always so under use_sim_time)",
                      (0.0, 0.5), True),
    "chunk_period_s": (0.5, "write the open MCAP chunk to the file at least this often (wall), s: "
                       "a SIGKILL or power loss loses at most this tail; 0 = at 1 MiB only",
                       (0.0, 60.0), True),
    "fsync": (True, "fsync the bag file after each chunk (a power loss then loses no more than "
              "a kill)", None, True),
    "match_check_period_s": (0.05, "how often (wall) the matched publishers are counted until "
                             "ready, s", (0.001, 10.0), True),
}
