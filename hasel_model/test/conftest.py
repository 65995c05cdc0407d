import pytest

from hasel_model import HaselModel, HaselParameters


@pytest.fixture
def model4():
    return HaselModel(HaselParameters.default(n=4))
