"""A real S3 API on 127.0.0.1 (moto's server), for the sweep's object-store storage."""

import contextlib
import logging
import os
from collections.abc import Iterator

#: Dummy credentials: moto accepts any; set before Ray starts, so that its worker processes inherit them.
CREDENTIALS = {"AWS_ACCESS_KEY_ID": "testing", "AWS_SECRET_ACCESS_KEY": "testing", "AWS_DEFAULT_REGION": "us-east-1"}


@contextlib.contextmanager
def s3_server(bucket: str) -> Iterator[str]:
    """
    Start moto's S3 server on a free port of 127.0.0.1 with ``bucket`` created (``CREDENTIALS`` must be in the
    environment).

    :return: the URI query that points pyarrow at it: ``?endpoint_override=127.0.0.1:PORT&scheme=http&region=...``
    """
    import pyarrow.fs
    from moto.server import ThreadedMotoServer

    logging.getLogger("werkzeug").setLevel(logging.ERROR)  # one line per request otherwise
    server = ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
    server.start()
    try:
        host, port = server.get_host_and_port()
        region = os.environ["AWS_DEFAULT_REGION"]
        admin = pyarrow.fs.S3FileSystem(
            endpoint_override=f"{host}:{port}", scheme="http", region=region, allow_bucket_creation=True
        )
        admin.create_dir(bucket)
        yield f"?endpoint_override={host}:{port}&scheme=http&region={region}"
    finally:
        server.stop()
