"""A local HTTP server that speaks OpenAI's ``/v1/chat/completions``, with scripted answers."""

from __future__ import annotations

import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer


class ScriptedVLM:
    """Answers requests in order from ``script``: "malformed", "out_of_range", "timeout", "500",
    or a dict (sent as the JSON answer). When the script runs out, ``default`` answers."""

    def __init__(self, script: list, default=None, delay: float = 2.0) -> None:
        self.script = list(script)
        self.default = default if default is not None else {"choice": 0, "node": "h0", "reason": "first"}
        self.delay = delay
        self.requests: list[dict] = []
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *a):  # quiet
                pass

            def do_POST(self):
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                outer.requests.append({"path": self.path, "body": body})
                step = outer.script.pop(0) if outer.script else outer.default
                if step == "timeout":
                    time.sleep(outer.delay)
                    step = outer.default
                if step == "500":
                    self.send_response(500)
                    self.send_header("Content-Type", "application/json")
                    self.end_headers()
                    self.wfile.write(b'{"error": {"message": "scripted failure"}}')
                    return
                if step == "malformed":
                    content = "I think the second one {choice: 1"
                elif step == "out_of_range":
                    content = json.dumps({"choice": 99, "node": "h9999", "reason": "out of range"})
                else:
                    content = json.dumps(step)
                reply = {
                    "id": "chatcmpl-test",
                    "object": "chat.completion",
                    "created": 0,
                    "model": body["model"],
                    "choices": [
                        {
                            "index": 0,
                            "finish_reason": "stop",
                            "message": {"role": "assistant", "content": content},
                        }
                    ],
                    "usage": {"prompt_tokens": 100, "completion_tokens": 10, "total_tokens": 110},
                }
                data = json.dumps(reply).encode()
                try:
                    self.send_response(200)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(data)))
                    self.end_headers()
                    self.wfile.write(data)
                except (BrokenPipeError, ConnectionResetError):  # the client gave up (a timeout)
                    pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}/v1"
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    def __enter__(self) -> ScriptedVLM:
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.server.shutdown()
        self.server.server_close()
