import pytest

import shapeservo_gym


@pytest.fixture(params=shapeservo_gym.ENV_IDS, ids=[i.split("/")[1] for i in shapeservo_gym.ENV_IDS])
def env_id(request):
    return request.param
