"""Set parameters of a running node through its parameter services; print the results.

Usage: set_param.py NODE JSON, with JSON a list of [name, value] pairs (the value's JSON
type gives the parameter type). Each parameter is set in its own request. Prints one JSON
line: a list of {"name", "successful", "reason"}. Exit status 0, or 3 if the node's
services did not appear within the timeout.
"""

from __future__ import annotations

import json
import sys

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient


def main(argv: list[str]) -> int:
    target, spec = argv[0], json.loads(argv[1])
    rclpy.init()
    node = Node("set_param_helper")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        client = AsyncParameterClient(node, target)
        if not client.wait_for_services(timeout_sec=60.0):
            print(json.dumps({"error": f"no parameter services for {target}"}), flush=True)
            return 3
        results = []
        for name, value in spec:
            future = client.set_parameters([Parameter(name, value=value)])
            executor.spin_until_future_complete(future, timeout_sec=30.0)
            res = future.result()
            if res is None:
                results.append({"name": name, "successful": False, "reason": "no answer"})
                continue
            r = res.results[0]
            results.append({"name": name, "successful": r.successful, "reason": r.reason})
        print(json.dumps(results), flush=True)
        return 0
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
